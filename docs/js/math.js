// Typeset the formulas that pymdownx.arithmatex (generic mode) marks, with the KaTeX
// vendored beside this file (no network: the site works offline and from file://).
// Inline math arrives as <span class="arithmatex">\(...\)</span>, display math as
// <div class="arithmatex">\[...\]</div>. A formula KaTeX cannot parse stays visible as
// its TeX source, with KaTeX's message in the tooltip.
(function () {
  "use strict";

  function typeset(root) {
    if (typeof katex === "undefined") {
      return;
    }
    var nodes = root.querySelectorAll(".arithmatex");
    for (var i = 0; i < nodes.length; i++) {
      var node = nodes[i];
      var tex = (node.textContent || "").trim();
      var display = node.tagName === "DIV";
      if (tex.indexOf("\\(") === 0 && tex.slice(-2) === "\\)") {
        tex = tex.slice(2, -2);
      } else if (tex.indexOf("\\[") === 0 && tex.slice(-2) === "\\]") {
        tex = tex.slice(2, -2);
        display = true;
      } else {
        continue;
      }
      try {
        katex.render(tex, node, { displayMode: display, throwOnError: true });
        node.classList.add("arithmatex-rendered");
      } catch (err) {
        node.setAttribute("title", String(err && err.message ? err.message : err));
        node.classList.add("arithmatex-error");
      }
    }
  }

  if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", function () {
      typeset(document);
    });
  } else {
    typeset(document);
  }
})();
