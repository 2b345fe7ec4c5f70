/* encircle episode viewer (schema encircle.viewer/1): hand-written, no dependencies.
 * World coordinates (x, y) are drawn as SVG user coordinates (x, -y), so that y points up.
 * Everything reads the embedded JSON only; nothing is fetched. */
(function () {
  "use strict";

  var DATA = JSON.parse(document.getElementById("encircle-data").textContent);
  var NS = document.getElementById("svg-ns").namespaceURI;
  var SC = DATA.scenario;
  var N = SC.n_pursuers;
  var B = DATA.bounds; // [xmin, ymin, xmax, ymax]
  var SIDE = B[2] - B[0];
  var LDEC = Math.max(0, DATA.decimals.length);
  var IDEC = Math.max(0, DATA.decimals.input);
  var VMAX = Math.max(SC.pursuer_speed, SC.evader_speed);
  var ARROW = 0.08 * SIDE / VMAX; // a full-speed move is drawn 8 % of the arena long
  var RAY = 2 * SIDE; // rays reach past every edge of the arena wherever the evader is
  var AGENT_R = 0.013 * SIDE;

  // paper's colours (as encircle.viz.plots): pursuers red, evader blue, hull brown
  var PURSUER = "#d62728", CHASER = "#ff9896", EVADER = "#1f77b4", HULL = "#8c4a1a";
  var SECTOR = ["#2ca02c", "#ff7f0e", "#9467bd", "#17becf", "#e377c2", "#bcbd22",
    "#7f7f7f", "#006d5b"];

  var LAYERS = [
    { id: "sectors", label: "sectors held", on: true, has: function (e) { return !!e.egp; } },
    { id: "guardians", label: "guardians' polygon", on: true,
      has: function (e) { return !!(e.guardians && e.guardians.length > 2); } },
    { id: "hull", label: "pursuers' hull", on: true, has: function () { return true; } },
    { id: "tube-sector", label: "tube: tightened sector", on: true,
      has: function (e) { return !!(e.tube && e.tube.sectors); } },
    { id: "tube-plan", label: "tube: nominal plan", on: true,
      has: function (e) { return !!(e.tube && e.tube.nominal); } },
    { id: "capture", label: "capture circle", on: true, has: function () { return true; } },
    { id: "trails", label: "trails", on: true, has: function () { return true; } },
    { id: "arrows", label: "move arrows", on: true, has: function () { return true; } }
  ];

  var maxStep = 0;
  DATA.episodes.forEach(function (e) { maxStep = Math.max(maxStep, e.steps); });

  var state = { step: 0, playing: false, speed: 10, layers: {} };
  var panels = [];

  // -- helpers -------------------------------------------------------------------------
  function el(name, attrs, parent) {
    var node = document.createElementNS(NS, name);
    if (attrs) { Object.keys(attrs).forEach(function (k) { node.setAttribute(k, attrs[k]); }); }
    if (parent) { parent.appendChild(node); }
    return node;
  }
  function html(name, attrs, parent, text) {
    var node = document.createElement(name);
    if (attrs) { Object.keys(attrs).forEach(function (k) { node.setAttribute(k, attrs[k]); }); }
    if (text !== undefined) { node.textContent = text; }
    if (parent) { parent.appendChild(node); }
    return node;
  }
  // an axis end value, at the page's rounding of lengths (exact far from the origin too)
  function tick(v) { return v.toFixed(LDEC); }
  function fmt(v, dec) { return v === null || v === undefined ? "n/a" : v.toFixed(dec); }
  function pt(x, y) { return x + "," + (-y); }
  function pursuer(e, f, i) { var k = (f * N + i) * 2; return [e.pursuers[k], e.pursuers[k + 1]]; }
  function evader(e, f) { return [e.evader[2 * f], e.evader[2 * f + 1]]; }
  function pInput(e, f, i) {
    if (f >= e.steps) { return null; }
    var k = (f * N + i) * 2; return [e.pursuer_inputs[k], e.pursuer_inputs[k + 1]];
  }
  function eInput(e, f) {
    if (f >= e.steps) { return null; }
    return [e.evader_inputs[2 * f], e.evader_inputs[2 * f + 1]];
  }
  function frameOf(e) { return Math.min(state.step, e.steps); }

  // convex hull (Andrew's monotone chain), counter-clockwise, for drawing only
  function hull(points) {
    var p = points.slice().sort(function (a, b) { return a[0] - b[0] || a[1] - b[1]; });
    if (p.length < 3) { return p; }
    function cross(o, a, b) { return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]); }
    var lower = [], upper = [], i;
    for (i = 0; i < p.length; i++) {
      while (lower.length >= 2 && cross(lower[lower.length - 2], lower[lower.length - 1], p[i]) <= 0) { lower.pop(); }
      lower.push(p[i]);
    }
    for (i = p.length - 1; i >= 0; i--) {
      while (upper.length >= 2 && cross(upper[upper.length - 2], upper[upper.length - 1], p[i]) <= 0) { upper.pop(); }
      upper.push(p[i]);
    }
    upper.pop(); lower.pop();
    return lower.concat(upper);
  }

  function arrowPath(x, y, u) {
    if (!u || u[0] === null || u[1] === null) { return ""; }
    var dx = u[0] * ARROW, dy = u[1] * ARROW, len = Math.sqrt(dx * dx + dy * dy);
    if (!(len > 1e-12)) { return ""; }
    var tx = x + dx, ty = y + dy, h = Math.min(0.02 * SIDE, 0.45 * len);
    var ux = dx / len, uy = dy / len;
    var lx = tx - h * (ux * 0.866 - uy * 0.5), ly = ty - h * (uy * 0.866 + ux * 0.5);
    var rx = tx - h * (ux * 0.866 + uy * 0.5), ry = ty - h * (uy * 0.866 - ux * 0.5);
    return "M" + pt(x, y) + "L" + pt(tx, ty) + "M" + pt(lx, ly) + "L" + pt(tx, ty) + "L" + pt(rx, ry);
  }

  // the guardians in force at frame f: those of t = 0 and the handovers of
  // guardian_rule="farthest" ([t, sector, from, to]: the new guardian plays from step t)
  function guardiansAt(e, f) {
    if (!e.handovers || !e.handovers.length) { return e.guardians; }
    var g = e.guardians.slice();
    e.handovers.forEach(function (h) { if (h[0] <= f) { g[h[1]] = h[3]; } });
    return g;
  }

  function roleOf(e, i, f) {
    if (e.guardians) {
      var moved = !!(e.handovers && e.handovers.length), g = guardiansAt(e, f || 0);
      var m = e.egp && !moved ? e.egp.pursuers.indexOf(i) : g.indexOf(i);
      if (m < 0 && e.egp) { m = g.indexOf(i); }
      if (m >= 0) { return { text: "guardian of sector " + m, sector: m }; }
      return { text: "chaser", sector: -1 };
    }
    return { text: "pursuer (" + e.strategy + ": no roles)", sector: -1 };
  }

  function outcome(e) {
    var cap = e.captured ? "captured at step " + e.capture_step : "not captured in " + e.steps + " steps";
    var enc = e.encirclement_kept ? "encirclement kept" : "encirclement lost at step " + e.first_violation;
    return cap + " \u00b7 " + enc;
  }

  // -- one panel per episode -------------------------------------------------------------
  function buildPanel(e, idx, parent) {
    var P = { e: e, idx: idx, layers: {} };
    var sec = html("section", { "class": "panel", "data-episode": String(idx),
      "aria-label": "Episode " + (idx + 1) + ": " + e.strategy + " vs " + e.evader_policy }, parent);
    html("h2", null, sec, e.strategy + " vs " + e.evader_policy + (e.seed === null ? "" : " (seed " + e.seed + ")"));
    html("p", { "class": "outcome" }, sec, outcome(e));
    // arena (square, sized to the viewport) with its axis labels; beside it (below it on a
    // narrow screen) the hover status and the chart
    var body = html("div", { "class": "panel-body" }, sec);
    var box = html("div", { "class": "arena-box" }, body);
    var yAxis = html("div", { "class": "axis-y", "aria-hidden": "true" }, box);
    html("span", null, yAxis, tick(B[3]));
    html("span", { "class": "axis-name" }, yAxis, "y");
    html("span", null, yAxis, tick(B[1]));
    var svg = el("svg", { "class": "arena", viewBox: [B[0], -B[3], SIDE, B[3] - B[1]].join(" "),
      role: "img", "aria-label": "Arena of " + e.strategy + ": pursuers in red, evader in blue" }, box);
    var xAxis = html("div", { "class": "axis-x", "aria-hidden": "true" }, box);
    html("span", null, xAxis, tick(B[0]));
    html("span", { "class": "axis-name" }, xAxis, "x");
    html("span", null, xAxis, tick(B[2]));
    var side = html("div", { "class": "panel-side" }, body);
    el("rect", { x: B[0], y: -B[3], width: SIDE, height: B[3] - B[1], fill: "#ffffff" }, svg);
    // axes through the origin, faint
    el("path", { d: "M" + B[0] + ",0H" + B[2] + "M0," + (-B[3]) + "V" + (-B[1]),
      stroke: "#ececec", "vector-effect": "non-scaling-stroke", "stroke-width": 1 }, svg);

    function layer(id) {
      var g = el("g", { "data-layer": id, "class": "layer" }, svg);
      P.layers[id] = g; return g;
    }
    // sectors: wedges and boundary rays in the evader-centred frame
    var gS = layer("sectors");
    P.sectorFrame = el("g", {}, gS);
    // one group per partition in force (egp-tmpc's re-partitions), shown from its step on
    P.sectorSets = [];
    P.shownSet = -1;
    if (e.egp) {
      var held = e.egp.partitions || [{ t: -1, start: e.egp.start, widths: e.egp.widths }];
      held.forEach(function (p) {
        var g = el("g", { "class": "sector-set", "data-from": p.t, visibility: "hidden" }, P.sectorFrame);
        var phi = p.start;
        p.widths.forEach(function (w, m) {
          var a = phi, b = phi + w, c = SECTOR[m % SECTOR.length];
          var d = "M0,0L" + pt(RAY * Math.cos(a), RAY * Math.sin(a)) + "A" + RAY + "," + RAY +
            " 0 " + (w > Math.PI ? 1 : 0) + " 0 " + pt(RAY * Math.cos(b), RAY * Math.sin(b)) + "Z";
          el("path", { d: d, fill: c, "fill-opacity": 0.08, stroke: "none", "data-sector": m }, g);
          el("line", { x1: 0, y1: 0, x2: RAY * Math.cos(a), y2: -RAY * Math.sin(a), stroke: c,
            "stroke-width": 1.5, "stroke-dasharray": "6 4", "vector-effect": "non-scaling-stroke",
            "data-sector": m, "class": "sector-ray" }, g);
          phi = b;
        });
        P.sectorSets.push({ t: p.t, g: g });
      });
    }
    var gT = layer("tube-sector");
    P.tubeFrame = el("g", {}, gT);
    if (e.tube && e.tube.sectors) {
      e.tube.sectors.forEach(function (flat, m) {
        var pts = [];
        for (var k = 0; k + 1 < flat.length; k += 2) { pts.push(pt(flat[k], flat[k + 1])); }
        var c = SECTOR[m % SECTOR.length];
        el("polygon", { points: pts.join(" "), fill: c, "fill-opacity": 0.12, stroke: c,
          "stroke-width": 1, "vector-effect": "non-scaling-stroke", "data-sector": m }, P.tubeFrame);
      });
    }
    P.hull = el("polygon", { fill: HULL, "fill-opacity": 0.05, stroke: HULL, "stroke-width": 1.5,
      "vector-effect": "non-scaling-stroke", "stroke-linejoin": "round" }, layer("hull"));
    P.guard = el("polygon", { fill: "none", stroke: "#2b6e2b", "stroke-width": 1.5,
      "stroke-dasharray": "2 3", "vector-effect": "non-scaling-stroke" }, layer("guardians"));
    var gTr = layer("trails");
    P.trails = [];
    P.trailPts = [];
    var i, f;
    for (i = 0; i <= N; i++) {
      var color = i < N ? (roleOf(e, i).sector >= 0 || !e.guardians ? PURSUER : CHASER) : EVADER;
      P.trails.push(el("polyline", { fill: "none", stroke: color, "stroke-opacity": 0.55,
        "stroke-width": 1.3, "vector-effect": "non-scaling-stroke" }, gTr));
      var list = [];
      for (f = 0; f <= e.steps; f++) {
        var q = i < N ? pursuer(e, f, i) : evader(e, f);
        list.push(q[0] === null || q[1] === null ? null : pt(q[0], q[1]));
      }
      P.trailPts.push(list);
    }
    P.capture = el("circle", { cx: 0, cy: 0, r: e.capture_radius, fill: EVADER, "fill-opacity": 0.06, stroke: EVADER,
      "stroke-width": 1, "stroke-dasharray": "3 2", "vector-effect": "non-scaling-stroke" }, layer("capture"));
    var gP = layer("tube-plan");
    P.planFrame = el("g", {}, gP);
    P.plans = [];
    P.planStarts = [];
    if (e.tube && e.tube.nominal) {
      var M = e.egp ? e.egp.widths.length : (e.guardians || []).length;
      for (var m = 0; m < M; m++) {
        P.plans.push(el("polyline", { fill: "none", stroke: SECTOR[m % SECTOR.length], "stroke-width": 2,
          "vector-effect": "non-scaling-stroke", "data-sector": m }, P.planFrame));
        // the plan's first point z_0 (the tube's centre); alone when plan_points is 1
        P.planStarts.push(el("circle", { r: 0.5 * AGENT_R, fill: "none", stroke: SECTOR[m % SECTOR.length],
          "stroke-width": 1.5, "vector-effect": "non-scaling-stroke", "data-sector": m,
          "class": "plan-start", visibility: "hidden" }, P.planFrame));
      }
    }
    var gA = layer("arrows");
    P.arrows = [];
    for (i = 0; i <= N; i++) {
      P.arrows.push(el("path", { fill: "none", stroke: i < N ? "#7a1010" : "#0d3d66", "stroke-width": 1.6,
        "stroke-linecap": "round", "vector-effect": "non-scaling-stroke" }, gA));
    }
    // agents on top
    var gAg = el("g", { "class": "agents" }, svg);
    P.agents = [];
    P.labels = [];
    for (i = 0; i <= N; i++) {
      var isP = i < N, role = isP ? roleOf(e, i) : null;
      var fill = isP ? (role.sector >= 0 || !e.guardians ? PURSUER : CHASER) : EVADER;
      var ring = isP && role.sector >= 0 ? SECTOR[role.sector % SECTOR.length] : "#ffffff";
      var c = el("circle", { r: AGENT_R, fill: fill, stroke: ring, "stroke-width": 2.2,
        "vector-effect": "non-scaling-stroke", "class": "agent", tabindex: 0,
        "data-agent": isP ? "p" + i : "e",
        "aria-label": isP ? "pursuer " + i + ", " + role.text : "evader" }, gAg);
      P.agents.push(c);
      P.labels.push(el("text", { "font-size": 0.032 * SIDE, fill: "#333", "pointer-events": "none",
        "aria-hidden": "true" }, gAg));
      P.labels[i].textContent = isP ? String(i) : "e";
      attachTooltip(c, P, i);
    }
    P.status = html("div", { "class": "status", "aria-live": "off" }, side, "");
    buildChart(P, side);
    panels.push(P);
    return P;
  }

  // -- chart: hull margin and distance to capture -----------------------------------------
  var CW = 400, CH = 150, CL = 50, CR = 8, CT = 20, CB = 32;
  function buildChart(P, parent) {
    var e = P.e;
    var svg = el("svg", { "class": "chart", viewBox: "0 0 " + CW + " " + CH, role: "img",
      "aria-label": "Hull margin and distance to capture against the step" }, parent);
    var vals = e.hull_margin.concat(e.distance_to_capture).filter(function (v) { return v !== null; });
    var lo = Math.min(0, Math.min.apply(null, vals.length ? vals : [0]));
    var hi = Math.max(0, Math.max.apply(null, vals.length ? vals : [1]));
    if (hi - lo < 1e-9) { hi = lo + 1; }
    var pad = 0.05 * (hi - lo); lo -= pad; hi += pad;
    function X(t) { return CL + (CW - CL - CR) * (maxStep > 0 ? t / maxStep : 0); }
    function Y(v) { return CT + (CH - CT - CB) * (hi - v) / (hi - lo); }
    P.X = X;
    el("rect", { x: CL, y: CT, width: CW - CL - CR, height: CH - CT - CB, fill: "#ffffff", stroke: "#d0d0d5" }, svg);
    if (e.steps < maxStep) {
      el("rect", { x: X(e.steps), y: CT, width: X(maxStep) - X(e.steps), height: CH - CT - CB,
        fill: "#e9e9ec" }, svg);
    }
    el("line", { x1: CL, x2: CW - CR, y1: Y(0), y2: Y(0), stroke: "#999", "stroke-dasharray": "3 3" }, svg);
    function series(arr, color, dash) {
      var d = "", pen = false;
      arr.forEach(function (v, t) {
        if (v === null) { pen = false; return; }
        d += (pen ? "L" : "M") + X(t).toFixed(2) + "," + Y(v).toFixed(2); pen = true;
      });
      el("path", { d: d, fill: "none", stroke: color, "stroke-width": 1.6, "stroke-dasharray": dash || "none" }, svg);
    }
    series(e.hull_margin, HULL);
    series(e.distance_to_capture, EVADER, "5 2");
    function txt(x, y, s, anchor, color) {
      var t = el("text", { x: x, y: y, "font-size": 10, fill: color || "#555", "text-anchor": anchor || "start" }, svg);
      t.textContent = s; return t;
    }
    txt(CL - 3, CT + 8, hi.toFixed(1), "end");
    txt(CL - 3, CH - CB, lo.toFixed(1), "end");
    if (Y(0) - CT > 14 && CH - CB - Y(0) > 14) { txt(CL - 3, Y(0) + 3, "0", "end"); }
    txt(CL, CH - CB + 12, "0", "middle");
    txt(CW - CR, CH - CB + 12, String(maxStep), "end");
    txt(CL + (CW - CL - CR) / 2, CH - 4, "step t", "middle", "#333");
    var yName = txt(12, CT + (CH - CT - CB) / 2, "margin / distance", "middle", "#333");
    yName.setAttribute("transform", "rotate(-90 12 " + (CT + (CH - CT - CB) / 2) + ")");
    el("line", { x1: CL, x2: CL + 14, y1: 9, y2: 9, stroke: HULL, "stroke-width": 1.6 }, svg);
    P.marginText = txt(CL + 18, 13, "", "start", "#333");
    el("line", { x1: CL + 190, x2: CL + 204, y1: 9, y2: 9, stroke: EVADER, "stroke-width": 1.6,
      "stroke-dasharray": "5 2" }, svg);
    P.distText = txt(CL + 208, 13, "", "start", "#333");
    P.cursor = el("line", { y1: CT, y2: CH - CB, stroke: "#d62728", "stroke-width": 1.5, "data-role": "cursor" }, svg);
  }

  // -- tooltip ---------------------------------------------------------------------------
  var tip = document.getElementById("tooltip");
  var hovered = null; // {P, i, x, y}
  function tipText(P, i) {
    var e = P.e, f = frameOf(e);
    if (i === N) {
      var w = eInput(e, f), q = evader(e, f);
      return "evader (" + e.evader_policy + ")\nposition (" + fmt(q[0], LDEC) + ", " + fmt(q[1], LDEC) + ")\n" +
        "input " + (w ? "(" + fmt(w[0], IDEC) + ", " + fmt(w[1], IDEC) + ")" : "none (game over)");
    }
    var role = roleOf(e, i, f), u = pInput(e, f, i), p = pursuer(e, f, i);
    var tube = "no tube (not a guardian)";
    if (role.sector >= 0) {
      tube = "tube status not recorded";
      if (e.tube && e.tube.status) {
        var M = e.egp ? e.egp.widths.length : e.guardians.length;
        tube = f < e.steps ? "tube: " + e.tube.status[f * M + role.sector] : "tube: game over";
      }
    }
    return "pursuer " + i + ": " + role.text + "\nposition (" + fmt(p[0], LDEC) + ", " + fmt(p[1], LDEC) + ")\n" +
      "input " + (u ? "(" + fmt(u[0], IDEC) + ", " + fmt(u[1], IDEC) + ")" : "none (game over)") + "\n" + tube;
  }
  function showTip() {
    if (!hovered) { tip.hidden = true; return; }
    tip.textContent = tipText(hovered.P, hovered.i);
    tip.hidden = false;
    var x = Math.min(hovered.x + 14, window.innerWidth - tip.offsetWidth - 4);
    var y = Math.min(hovered.y + 14, window.innerHeight - tip.offsetHeight - 4);
    tip.style.left = Math.max(4, x) + "px"; tip.style.top = Math.max(4, y) + "px";
  }
  function attachTooltip(c, P, i) {
    function at(ev) { hovered = { P: P, i: i, x: ev.clientX, y: ev.clientY }; showTip(); }
    c.addEventListener("pointerenter", at);
    c.addEventListener("pointermove", at);
    c.addEventListener("pointerleave", function () { hovered = null; showTip(); });
    c.addEventListener("focus", function () {
      var r = c.getBoundingClientRect(); hovered = { P: P, i: i, x: r.right, y: r.bottom }; showTip();
    });
    c.addEventListener("blur", function () { hovered = null; showTip(); });
  }

  // -- drawing one step --------------------------------------------------------------------
  function drawPanel(P) {
    var e = P.e, f = frameOf(e), i;
    var ev = evader(e, f), shift = "translate(" + ev[0] + "," + (-ev[1]) + ")";
    P.sectorFrame.setAttribute("transform", shift);
    if (P.sectorSets.length) {
      // the partition in force at step f: the last one adopted at or before f
      var k = 0;
      for (var j = 1; j < P.sectorSets.length; j++) { if (P.sectorSets[j].t <= f) { k = j; } }
      if (k !== P.shownSet) {
        if (P.shownSet >= 0) { P.sectorSets[P.shownSet].g.setAttribute("visibility", "hidden"); }
        P.sectorSets[k].g.setAttribute("visibility", "visible");
        P.shownSet = k;
      }
    }
    P.tubeFrame.setAttribute("transform", shift);
    P.planFrame.setAttribute("transform", shift);
    P.capture.setAttribute("cx", ev[0]); P.capture.setAttribute("cy", -ev[1]);
    var pts = [];
    for (i = 0; i <= N; i++) {
      var q = i < N ? pursuer(e, f, i) : ev;
      if (i < N) { pts.push(q); }
      P.agents[i].setAttribute("cx", q[0]); P.agents[i].setAttribute("cy", -q[1]);
      P.labels[i].setAttribute("x", q[0] + 1.1 * AGENT_R); P.labels[i].setAttribute("y", -q[1] - 1.1 * AGENT_R);
      P.trails[i].setAttribute("points", P.trailPts[i].slice(0, f + 1).filter(function (s) { return s !== null; }).join(" "));
      P.arrows[i].setAttribute("d", arrowPath(q[0], q[1], i < N ? pInput(e, f, i) : eInput(e, f)));
    }
    P.hull.setAttribute("points", hull(pts).map(function (p) { return pt(p[0], p[1]); }).join(" "));
    if (e.guardians && e.guardians.length > 2) {
      P.guard.setAttribute("points", guardiansAt(e, f).map(function (g) { var p = pursuer(e, f, g); return pt(p[0], p[1]); }).join(" "));
    }
    if (e.handovers && e.handovers.length) {  // roles that change: the markers of frame f
      for (i = 0; i < N; i++) {
        var r = roleOf(e, i, f);
        P.agents[i].setAttribute("fill", r.sector >= 0 ? PURSUER : CHASER);
        P.agents[i].setAttribute("stroke", r.sector >= 0 ? SECTOR[r.sector % SECTOR.length] : "#ffffff");
        P.agents[i].setAttribute("aria-label", "pursuer " + i + ", " + r.text);
      }
    }
    if (P.plans.length) {
      var K1 = e.tube.plan_points, M = P.plans.length, fp = Math.min(f, e.steps - 1);
      P.plans.forEach(function (line, m) {
        var s = [], z0 = null;
        if (fp >= 0) {
          for (var k = 0; k < K1; k++) {
            var j = ((fp * M + m) * K1 + k) * 2;
            var x = e.tube.nominal[j], y = e.tube.nominal[j + 1];
            if (k === 0 && x !== null && y !== null) { z0 = [x, y]; }
            s.push(pt(x, y));
          }
        }
        line.setAttribute("points", s.join(" "));
        var c = P.planStarts[m];
        if (z0) {
          c.setAttribute("cx", z0[0]); c.setAttribute("cy", -z0[1]);
          c.setAttribute("visibility", "visible");
        } else {
          c.setAttribute("visibility", "hidden");
        }
      });
    }
    P.cursor.setAttribute("x1", P.X(f)); P.cursor.setAttribute("x2", P.X(f));
    var hm = e.hull_margin[f], dc = e.distance_to_capture[f];
    P.marginText.textContent = "hull margin " + fmt(hm, LDEC);
    P.distText.textContent = "distance to capture " + fmt(dc, LDEC);
    var held = state.step > e.steps;
    P.status.textContent = held ? "game over at step " + e.steps + ": holding the last frame" :
      "step " + f + (e.encircled[f] ? "" : " \u00b7 NOT encircled");
    P.status.className = "status" + (held ? " held" : "");
  }

  var slider = document.getElementById("step");
  var out = document.getElementById("step-out");
  var playBtn = document.getElementById("play");
  function render() {
    slider.value = String(state.step);
    out.textContent = "step " + state.step + " / " + maxStep;
    panels.forEach(drawPanel);
    if (hovered) { showTip(); }
  }
  function setStep(k) {
    var v = Math.round(Number(k));
    if (!isFinite(v)) { return; }
    state.step = Math.max(0, Math.min(maxStep, v));
    render();
  }

  // -- playback ----------------------------------------------------------------------------
  var lastT = null, acc = 0;
  function frame(ts) {
    if (!state.playing) { lastT = null; return; }
    if (lastT !== null) { acc += (ts - lastT) / 1000 * state.speed; }
    lastT = ts;
    if (acc >= 1) {
      var n = Math.floor(acc); acc -= n;
      setStep(state.step + n);
      if (state.step >= maxStep) { pause(); return; }
    }
    window.requestAnimationFrame(frame);
  }
  function play() {
    if (state.playing) { return; }
    if (state.step >= maxStep) { setStep(0); }
    state.playing = true; acc = 0; lastT = null;
    playBtn.innerHTML = "&#10074;&#10074;"; playBtn.setAttribute("aria-label", "Pause");
    window.requestAnimationFrame(frame);
  }
  function pause() {
    state.playing = false;
    playBtn.innerHTML = "&#9654;"; playBtn.setAttribute("aria-label", "Play");
  }
  function toggle() { if (state.playing) { pause(); } else { play(); } }

  // -- layers ------------------------------------------------------------------------------
  var boxes = {};
  function applyLayer(id) {
    var on = state.layers[id];
    panels.forEach(function (P) {
      var g = P.layers[id];
      if (on) { g.removeAttribute("display"); } else { g.setAttribute("display", "none"); }
      g.setAttribute("data-visible", on ? "1" : "0");
    });
  }
  function setLayer(id, on) {
    if (!(id in boxes)) { throw new Error("unknown layer " + id); }
    if (boxes[id].disabled) { on = false; }
    state.layers[id] = !!on; boxes[id].checked = !!on; applyLayer(id);
  }
  function buildLayers() {
    var fs = document.getElementById("layers");
    LAYERS.forEach(function (L) {
      var available = DATA.episodes.some(L.has);
      var id = "layer-" + L.id;
      var lab = html("label", { "for": id }, fs);
      var box = html("input", { type: "checkbox", id: id, "data-layer-toggle": L.id }, lab);
      lab.appendChild(document.createTextNode(" " + L.label));
      box.disabled = !available;
      if (!available) {
        lab.className = "disabled";
        lab.title = "not recorded in these episodes";
        lab.appendChild(document.createTextNode(" (no data)"));
      }
      boxes[L.id] = box;
      box.addEventListener("change", function () { setLayer(L.id, box.checked); });
      state.layers[L.id] = available && L.on;
      box.checked = state.layers[L.id];
    });
  }

  // -- wiring ------------------------------------------------------------------------------
  function init() {
    slider.max = String(maxStep);
    buildLayers();
    var host = document.getElementById("panels");
    DATA.episodes.forEach(function (e, k) { buildPanel(e, k, host); });
    var legend = html("p", { "class": "legend" }, document.querySelector("main"),
      "Pursuers red (guardians ringed in their sector's colour, chasers pale), evader blue, " +
      "hull brown, guardians' polygon dashed green. Arrows: input \u00d7 " + ARROW.toPrecision(3) +
      " (a full-speed move is 8 % of the arena). Capture radius r_c = " + DATA.episodes.map(function (e) { return e.capture_radius; })
        .filter(function (r, k, all) { return all.indexOf(r) === k; }).join(" / ") + ". Chart: hull margin " +
      "(solid brown) and distance to capture (dashed blue); the grey band is after an episode's end. " +
      "Coordinates rounded to 1e-" + LDEC + ".");
    legend.id = "legend";
    LAYERS.forEach(function (L) { applyLayer(L.id); });
    slider.addEventListener("input", function () { setStep(slider.value); });
    playBtn.addEventListener("click", toggle);
    document.getElementById("prev").addEventListener("click", function () { pause(); setStep(state.step - 1); });
    document.getElementById("next").addEventListener("click", function () { pause(); setStep(state.step + 1); });
    var speed = document.getElementById("speed");
    state.speed = Number(speed.value);
    speed.addEventListener("change", function () { state.speed = Number(speed.value); });
    document.addEventListener("keydown", function (ev) {
      var t = ev.target, tag = t && t.tagName ? t.tagName.toLowerCase() : "";
      if (tag === "select" || ev.altKey || ev.ctrlKey || ev.metaKey) { return; }
      var native = tag === "button" || (tag === "input" && t.type === "checkbox");
      var k = ev.key, n = ev.shiftKey ? 10 : 1;
      if (k === "ArrowRight" || k === "ArrowUp") { pause(); setStep(state.step + n); }
      else if (k === "ArrowLeft" || k === "ArrowDown") { pause(); setStep(state.step - n); }
      else if (k === "Home") { pause(); setStep(0); }
      else if (k === "End") { pause(); setStep(maxStep); }
      else if ((k === " " || k === "Spacebar") && !native) { toggle(); }
      else { return; }
      ev.preventDefault();
    });
    render();
  }

  function snapshot() {
    return {
      step: state.step, maxStep: maxStep, playing: state.playing, speed: state.speed,
      layers: Object.keys(boxes).reduce(function (o, id) {
        o[id] = { on: state.layers[id], disabled: boxes[id].disabled }; return o;
      }, {}),
      panels: panels.map(function (P) {
        function read(c) { return [Number(c.getAttribute("cx")), -Number(c.getAttribute("cy"))]; }
        return {
          frame: frameOf(P.e),
          pursuers: P.agents.slice(0, N).map(read),
          evader: read(P.agents[N]),
          visible: Object.keys(P.layers).reduce(function (o, id) {
            o[id] = P.layers[id].getAttribute("display") !== "none"; return o;
          }, {})
        };
      })
    };
  }

  init();
  window.encircleViewer = {
    data: DATA, state: snapshot, setStep: setStep, setLayer: setLayer, play: play, pause: pause,
    layers: LAYERS.map(function (L) { return L.id; })
  };
}());
