"""Compiled :func:`encircle.capture_bound._solve`: the dominance evader's per-step solve.

Ported from :mod:`encircle.capture_bound` (the reference, run by the ``python`` backend):

* :func:`phi_box` / :func:`phi_disk`: ``_phi_box`` and the disk branch of ``reach_times``
  (``min_i a_i(w)`` for rows ``w``), element by element;
* :func:`refine`: ``_refine`` with ``_project``;
* :func:`clearance_min`: ``min(_clearance_list(...))``;
* :func:`crosses_cover`: ``_crosses_cover`` (the bit masks of rows per column become a
  boolean grid: the same cells, so the same answer);
* :func:`level_survivor`: ``_level_survivor`` with the whole ``_Level`` search
  (``survives``, ``to_velocity``, ``clear``, ``probe``, ``_disk_search`` and the
  candidates of ``_box_crossings`` in the order the generator yields them);
* :func:`solve`: the whole of ``_solve`` for the box norm and the disk (samples, refine,
  the galloping and bisection level search, the certificate and the binding pursuers);
* :func:`solve_many`: :func:`solve` on many states in one call (the batched dominance
  evader, :mod:`encircle.batch.evaders`).

Why the bits are the same: every value is formed by the same IEEE double operations in
the same order as the reference (Numba without ``fastmath`` neither reassociates nor fuses
multiply-adds). NumPy's elementwise ``maximum`` / ``minimum`` are written out with their
semantics (:func:`_npmax`, :func:`_npmin`), Python's ``max`` / ``min`` with theirs
(:func:`_pymax`, :func:`_pymin`; they differ only on ties of signed zeros and on NaN);
``math.hypot`` (CPython's) is :func:`encircle._kernels.common.hypot`, while ``np.hypot``
(the C library's, in ``_project``) is Numba's ``math.hypot``, which calls the same C
function. Reductions are ``min`` / ``max`` / first ``argmax`` (order-free up to ties, which
take the first as NumPy and Python do); the sums over an axis of length 2 are the single
addition ``x[0] + x[1]``. The move-to-front order of ``_Level`` only speeds up the
rejections: the answers never depend on it (see ``_Level.clear``).

Rare branches are not ported: :func:`solve` returns status ``1`` (and the caller runs the
reference) when the speed ``u'_e`` is not positive (the ``"stationary"`` method) or when
a box-norm reach time needs the masked branch of ``reach_times`` (a closing speed or a
denominator not positive, possible only when ``u_e >= u_p``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from encircle._kernels.common import hypot

__all__ = [
    "clearance_min",
    "crosses_cover",
    "level_survivor",
    "phi_box",
    "phi_disk",
    "refine",
    "solve",
    "solve_many",
]

_CLEARANCE_RTOL = 1e-9
_ON_CURVE_RTOL = 1e-9
_REFINE_START = 0.05
_REFINE_MIN = 1e-12
_PROBE_REFINE_ITERS = 8
_SQRT_HALF = math.sqrt(0.5)
_QX = (1.0, -1.0, -1.0, 1.0)
_QY = (1.0, 1.0, -1.0, -1.0)


# -- scalar semantics ----------------------------------------------------------------------
@numba.njit(cache=True)
def _npmax(a: float, b: float) -> float:
    """``np.maximum(a, b)``: ``a`` on ties (signed zeros) and NaN propagated."""
    return a if (a >= b or a != a) else b


@numba.njit(cache=True)
def _npmin(a: float, b: float) -> float:
    """``np.minimum(a, b)``: ``a`` on ties (signed zeros) and NaN propagated."""
    return a if (a <= b or a != a) else b


@numba.njit(cache=True)
def _pymax(a: float, b: float) -> float:
    """Python's ``max(a, b)``: the first unless the second is larger."""
    return b if b > a else a


@numba.njit(cache=True)
def _pymin(a: float, b: float) -> float:
    """Python's ``min(a, b)``: the first unless the second is smaller."""
    return b if b < a else a


# -- reach times -----------------------------------------------------------------------------
@numba.njit(cache=True)
def box_constants(pts: np.ndarray, rc: float) -> np.ndarray:
    """The constants of ``_BoxOffsets``, one row per pursuer.

    Columns ``sg_x, sg_y, al_x - r_c, al_y - r_c, al_x, al_y, Q`` (the same scalar
    operations as ``_BoxOffsets.__init__``).
    """
    n = pts.shape[0]
    out = np.empty((n, 7))
    rr = rc * rc
    for i in range(n):
        x = pts[i, 0]
        y = pts[i, 1]
        ax = abs(x)
        ay = abs(y)
        out[i, 0] = 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0
        out[i, 1] = 1.0 if y > 0.0 else -1.0 if y < 0.0 else 0.0
        out[i, 2] = ax - rc
        out[i, 3] = ay - rc
        out[i, 4] = ax
        out[i, 5] = ay
        out[i, 6] = ax * ax + ay * ay - rr
    return out


@numba.njit(cache=True)
def phi_box(cst: np.ndarray, w: np.ndarray, up: float, rc: float, out: np.ndarray) -> bool:
    """``_phi_box`` into ``out`` (length ``len(w)``); False if it needs ``reach_times``.

    The unmasked branch, element by element: False as soon as a closing speed or a
    denominator is not positive (the reference then hands the whole array to
    :func:`~encircle.capture_bound.reach_times`, whose masked branch is not ported).
    """
    n = cst.shape[0]
    for m in range(w.shape[0]):
        wx = w[m, 0]
        wy = w[m, 1]
        best = 0.0
        for i in range(n):
            vx = up + cst[i, 0] * wx
            vy = up + cst[i, 1] * wy
            if not (vx > 0.0 and vy > 0.0):
                return False
            alx = cst[i, 4]
            aly = cst[i, 5]
            Q = cst[i, 6]
            V = vx * vx + vy * vy
            P = alx * vx + aly * vy
            den = P + math.sqrt(_npmax(P * P - V * Q, 0.0))
            if not den > 0.0:
                return False
            r1x = cst[i, 2] / vx
            r1y = cst[i, 3] / vy
            zx = alx / vx
            zy = aly / vy
            a = _npmax(_npmax(r1x, r1y), _npmin(Q / den, _npmin(zx, zy)))
            a = _npmax(a, 0.0)
            best = a if i == 0 else _npmin(best, a)  # (the reduction .min(axis=0))
        out[m] = best
    return True


@numba.njit(cache=True)
def phi_disk(pts: np.ndarray, w: np.ndarray, up: float, rc: float, out: np.ndarray) -> None:
    """``reach_times(pts, w, up, rc, "2").min(axis=0)`` into ``out``, element by element."""
    n = pts.shape[0]
    for m in range(w.shape[0]):
        wx = w[m, 0]
        wy = w[m, 1]
        A = _npmax(up * up - (wx * wx + wy * wy), 0.0)
        best = 0.0
        for i in range(n):
            dx = pts[i, 0]
            dy = pts[i, 1]
            B = up * rc + dx * wx + dy * wy
            C = dx * dx + dy * dy - rc * rc
            den = B + math.sqrt(_npmax(B * B + A * C, 0.0))
            a = C / den if den > 0.0 else math.inf
            best = a if i == 0 else _npmin(best, a)  # (the reduction .min(axis=0))
        out[m] = best


@numba.njit(cache=True)
def _phi(
    pts: np.ndarray, cst: np.ndarray, w: np.ndarray, up: float, rc: float, disk: bool
) -> tuple[bool, np.ndarray]:
    out = np.empty(w.shape[0])
    if disk:
        phi_disk(pts, w, up, rc, out)
        return True, out
    return phi_box(cst, w, up, rc, out), out


@numba.njit(cache=True)
def _argmax(f: np.ndarray) -> int:
    """``np.argmax``: the first maximum (the first NaN, if any)."""
    k = 0
    best = f[0]
    if best != best:
        return 0
    for i in range(1, f.shape[0]):
        x = f[i]
        if x != x:
            return i
        if x > best:
            best = x
            k = i
    return k


@numba.njit(cache=True)
def _argmin(f: np.ndarray) -> int:
    """``np.argmin``: the first minimum (the first NaN, if any)."""
    k = 0
    best = f[0]
    if best != best:
        return 0
    for i in range(1, f.shape[0]):
        x = f[i]
        if x != x:
            return i
        if x < best:
            best = x
            k = i
    return k


# (the row offsets below are passed as computed values, not literals: a literal argument
# compiles a specialisation of its own)
@numba.njit(cache=True)
def _scaled_into(out: np.ndarray, start: int, unit: np.ndarray, scale: float) -> None:
    """``out[start:start + len(unit)] = scale * unit``, element by element."""
    for r in range(unit.shape[0]):
        out[start + r, 0] = scale * unit[r, 0]
        out[start + r, 1] = scale * unit[r, 1]


@numba.njit(cache=True)
def _project_rows(u: np.ndarray, radius: float, disk: bool) -> None:
    """``_project(u, radius, norm)`` in place (``radius > 0``)."""
    _project_range(u, u.shape[0] - u.shape[0], u.shape[0], radius, disk)  # all rows


@numba.njit(cache=True)
def _project_range(u: np.ndarray, start: int, stop: int, radius: float, disk: bool) -> None:
    """:func:`_project_rows` on the rows ``start:stop`` of ``u``."""
    for m in range(start, stop):
        if disk:
            n = math.hypot(u[m, 0], u[m, 1])  # the C library's hypot, as np.hypot
            if n > radius:
                s = radius / n
                u[m, 0] = u[m, 0] * s
                u[m, 1] = u[m, 1] * s
        else:
            u[m, 0] = _npmin(_npmax(u[m, 0], -radius), radius)
            u[m, 1] = _npmin(_npmax(u[m, 1], -radius), radius)


@numba.njit(cache=True)
def refine(
    pts: np.ndarray,
    cst: np.ndarray,
    w0x: float,
    w0y: float,
    f0: float,
    up: float,
    ue: float,
    disk: bool,
    rc: float,
    iters: int,
    pattern: np.ndarray,
    scales: np.ndarray,
) -> tuple[bool, float, float, float]:
    """``_refine`` (``ue > 0``): ``(ok, w_x, w_y, phi)``; ``ok`` False as :func:`phi_box`.

    ``pattern`` is ``_REFINE_PATTERN.reshape(-1, 2)`` and ``scales`` ``_REFINE_SCALES``.
    """
    step = _REFINE_START * ue
    cand = np.empty_like(pattern)
    last = scales[scales.shape[0] - 1] / 4.0
    for _ in range(iters):
        if step < _REFINE_MIN * ue or not math.isfinite(f0):
            break
        for m in range(pattern.shape[0]):
            cand[m, 0] = w0x + step * pattern[m, 0]
            cand[m, 1] = w0y + step * pattern[m, 1]
        _project_range(cand, cand.shape[0] - pattern.shape[0], cand.shape[0], ue, disk)  # all
        ok, f = _phi(pts, cst, cand, up, rc, disk)
        if not ok:
            return False, w0x, w0y, f0
        k = _argmax(f)
        if f[k] > f0:
            w0x, w0y, f0 = cand[k, 0], cand[k, 1], f[k]
            step = _pymin(step * scales[k // 8] * 4.0, _REFINE_START * ue)
        else:
            step *= last
    return True, w0x, w0y, f0


# -- clearances ----------------------------------------------------------------------------
@numba.njit(cache=True)
def clearance(
    d: np.ndarray, wx: float, wy: float, s: int, up: float, rc: float, disk: bool
) -> np.ndarray:
    """``_clearance_list(d, w, s, up, rc, norm)`` as an array."""
    sx, sy, su = s * wx, s * wy, s * up
    out = np.empty(d.shape[0])
    for i in range(d.shape[0]):
        cx = d[i, 0]
        cy = d[i, 1]
        if disk:
            out[i] = _pymax(hypot(sx - cx, sy - cy) - su, 0.0) - rc
        else:
            qx, qy = abs(sx - cx) - su, abs(sy - cy) - su
            out[i] = hypot(qx if qx > 0.0 else 0.0, qy if qy > 0.0 else 0.0) - rc
    return out


@numba.njit(cache=True)
def clearance_min(
    d: np.ndarray, wx: float, wy: float, s: int, up: float, rc: float, disk: bool
) -> float:
    """``min(_clearance_list(d, w, s, up, rc, norm))``."""
    c = clearance(d, wx, wy, s, up, rc, disk)
    best = c[0]
    for i in range(1, c.shape[0]):
        best = _pymin(best, c[i])
    return float(best)


# -- the box cover ---------------------------------------------------------------------------
@numba.njit(cache=True)
def _insertion_sort(a: np.ndarray) -> None:
    """Sort ``a`` in place, stably (as Python's ``sorted``: equal keys keep their order).

    The few dozen edges of :func:`crosses_cover`: an insertion sort, far cheaper to compile
    than ``np.sort``. The sorted values are the same as ``sorted``'s, ties included (a
    zero of either sign stays where the stable sort leaves it).
    """
    for i in range(1, a.shape[0]):
        x = a[i]
        j = i - 1
        while j >= 0 and a[j] > x:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = x


@numba.njit(cache=True)
def _bisect(a: np.ndarray, x: float, right: bool) -> int:
    """``bisect.bisect_right(a, x)`` if ``right``, else ``bisect.bisect_left(a, x)``."""
    lo = 0
    hi = a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if right:
            if x < a[mid]:
                hi = mid
            else:
                lo = mid + 1
        elif a[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@numba.njit(cache=True)
def crosses_cover(pts: np.ndarray, R: float, h: float, rc: float, rounded: bool) -> bool:
    """``_crosses_cover(pts, R, h, rc, rounded)``, with a boolean grid of cells."""
    n = pts.shape[0]
    ext = h + rc
    nR = -R
    rects = np.empty((2 * n, 4))
    nr = 0
    for pass_ in range(2):
        half_x = ext if pass_ == 0 else h
        half_y = h if pass_ == 0 else ext
        for i in range(n):
            cx = pts[i, 0]
            cy = pts[i, 1]
            xlo, xhi, ylo, yhi = cx - half_x, cx + half_x, cy - half_y, cy + half_y
            if nR > xlo:
                xlo = nR
            if xhi > R:
                xhi = R
            if nR > ylo:
                ylo = nR
            if yhi > R:
                yhi = R
            if xlo < xhi and ylo < yhi:
                rects[nr, 0] = xlo
                rects[nr, 1] = xhi
                rects[nr, 2] = ylo
                rects[nr, 3] = yhi
                nr += 1
    if nr == 0:
        return False
    xe = np.empty(2 * nr + 2)
    ye = np.empty(2 * nr + 2)
    xe[0] = nR
    xe[1] = R
    ye[0] = nR
    ye[1] = R
    for r in range(nr):
        xe[2 + r] = rects[r, 0]
        xe[2 + nr + r] = rects[r, 1]
        ye[2 + r] = rects[r, 2]
        ye[2 + nr + r] = rects[r, 3]
    _insertion_sort(xe)
    _insertion_sort(ye)
    xs = np.empty((xe.shape[0] - 1, 2))
    ys = np.empty((ye.shape[0] - 1, 2))
    nx = 0
    for j in range(xe.shape[0] - 1):
        if xe[j + 1] > xe[j]:
            xs[nx, 0] = xe[j]
            xs[nx, 1] = xe[j + 1]
            nx += 1
    ny = 0
    for j in range(ye.shape[0] - 1):
        if ye[j + 1] > ye[j]:
            ys[ny, 0] = ye[j]
            ys[ny, 1] = ye[j + 1]
            ny += 1
    mx = np.empty(nx)
    my = np.empty(ny)
    for j in range(nx):
        mx[j] = 0.5 * (xs[j, 0] + xs[j, 1])
    for j in range(ny):
        my[j] = 0.5 * (ys[j, 0] + ys[j, 1])
    grid = np.zeros((nx, ny), dtype=np.bool_)
    right = nx > -1  # True and False as values, not literals: one specialisation
    left = not right
    for r in range(nr):
        b = _bisect(my, rects[r, 3], right)
        a = _bisect(my, rects[r, 2], left)
        if b > a:
            j0 = _bisect(mx, rects[r, 0], left)
            j1 = _bisect(mx, rects[r, 1], right)
            for j in range(j0, j1):
                for i in range(a, b):
                    grid[j, i] = True
    for j in range(nx):
        x1 = xs[j, 0]
        x2 = xs[j, 1]
        for i in range(ny):
            if grid[j, i]:
                continue
            if not rounded:
                return False
            y1 = ys[i, 0]
            y2 = ys[i, 1]
            inside = False
            for k in range(n):
                cx = pts[k, 0]
                cy = pts[k, 1]
                ax = _pymax(abs(x1 - cx), abs(x2 - cx)) - h
                ay = _pymax(abs(y1 - cy), abs(y2 - cy)) - h
                if ax <= rc and ay <= rc and hypot(_pymax(ax, 0.0), _pymax(ay, 0.0)) <= rc:
                    inside = True
                    break
            if not inside:
                return False
    return True


# -- the exact level test --------------------------------------------------------------------
@numba.njit(cache=True)
def _survives(
    pts: np.ndarray, t: int, up: float, rc: float, disk: bool, tol: float, wx: float, wy: float
) -> bool:
    """``_Level.survives``."""
    sx, sy, su = t * wx, t * wy, t * up
    for i in range(pts.shape[0]):
        cx = pts[i, 0]
        cy = pts[i, 1]
        if disk:
            c = _pymax(hypot(sx - cx, sy - cy) - su, 0.0) - rc
        else:
            qx, qy = abs(sx - cx) - su, abs(sy - cy) - su
            if not (qx > 0.0 or qy > 0.0):
                return False
            c = hypot(qx if qx > 0.0 else 0.0, qy if qy > 0.0 else 0.0) - rc
        if not c > tol:
            return False
    return True


@numba.njit(cache=True)
def _to_velocity(px: float, py: float, t: int, ue: float, disk: bool) -> tuple[float, float]:
    """``_Level.to_velocity``."""
    wx, wy = px / t, py / t
    if disk:
        n = hypot(wx, wy)
        if n > ue:
            wx, wy = wx * (ue / n), wy * (ue / n)
        return wx, wy
    return _pymin(_pymax(wx, -ue), ue), _pymin(_pymax(wy, -ue), ue)


@numba.njit(cache=True)
def _clear(
    pts: np.ndarray,
    order: np.ndarray,
    R: float,
    h: float,
    rc: float,
    rho: float,
    disk: bool,
    px: float,
    py: float,
    ka: int,
    kb: int,
) -> float:
    """``_Level.clear``, with NaN for None (``order``: the move-to-front permutation)."""
    D = R + h + rc
    if ka != 0 and kb != 0:
        if disk:
            dep = R - hypot(px, py)
        else:
            qx, qy = abs(px) - R, abs(py) - R
            if qx > 0.0 or qy > 0.0:
                dep = -hypot(_pymax(qx, 0.0), _pymax(qy, 0.0))
            else:
                dep = -_pymax(qx, qy)
        D = _pymin(D, dep)
        if not D > 0.0:
            return math.nan
    for pos in range(order.shape[0]):
        j = order[pos]
        k = j + 1
        if k == ka or k == kb:  # noqa: SIM109 (two scalar tests in a kernel)
            continue
        cx = pts[j, 0]
        cy = pts[j, 1]
        if disk:
            s = hypot(px - cx, py - cy) - rho
        else:
            qx, qy = abs(px - cx) - h, abs(py - cy) - h
            if qx > 0.0:
                s = hypot(qx, qy if qy > 0.0 else 0.0) - rho
            elif qy > 0.0:
                s = hypot(0.0, qy) - rho
            else:
                s = -rho
        if not s > 0.0:
            if pos:
                for q in range(pos, 0, -1):
                    order[q] = order[q - 1]
                order[0] = j
            return math.nan
        if s < D:
            D = s
    return D


@numba.njit(cache=True)
def _probe(
    pts: np.ndarray,
    t: int,
    up: float,
    ue: float,
    rc: float,
    disk: bool,
    tol: float,
    px: float,
    py: float,
    D: float,
    bx: float,
    by: float,
) -> tuple[bool, float, float]:
    """``_Level.probe``: ``(found, w_x, w_y)``."""
    for f in (1.0, 1.0 / 16.0, 1.0 / 256.0):
        eta = 0.5 * D * f
        wx, wy = _to_velocity(px + eta * bx, py + eta * by, t, ue, disk)
        if _survives(pts, t, up, rc, disk, tol, wx, wy):
            return True, wx, wy
    return False, 0.0, 0.0


@numba.njit(cache=True)
def _circle_circle(
    x1: float, y1: float, r1: float, x2: float, y2: float, r2: float, atol: float
) -> tuple[int, float, float, float, float]:
    """``_circle_circle``: ``(count, x_a, y_a, x_b, y_b)`` with ``count`` 0 or 2."""
    dx, dy = x2 - x1, y2 - y1
    dist = hypot(dx, dy)
    if not (0.0 < dist <= r1 + r2 + atol and dist >= abs(r1 - r2) - atol):
        return 0, 0.0, 0.0, 0.0, 0.0
    a = (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * dist)
    hgt = math.sqrt(_pymax(r1 * r1 - a * a, 0.0))
    ux, uy = dx / dist, dy / dist
    bx, by = x1 + a * ux, y1 + a * uy
    return 2, bx - hgt * uy, by + hgt * ux, bx + hgt * uy, by - hgt * ux


@numba.njit(cache=True)
def _disk_search(
    pts: np.ndarray,
    order: np.ndarray,
    t: int,
    up: float,
    ue: float,
    rc: float,
    tol: float,
    atol: float,
    R: float,
    h: float,
    rho: float,
) -> tuple[bool, float, float]:
    """``_Level._disk_search``."""
    disk = pts.shape[0] >= 0  # True, typed bool (a literal would compile the callees once more)
    D0 = R + h + rc
    n = pts.shape[0]
    for i in range(n + 1):
        if i == 0:
            x1, y1, r1 = 0.0, 0.0, R
        else:
            x1, y1, r1 = pts[i - 1, 0], pts[i - 1, 1], rho
        s1 = -1.0 if i == 0 else 1.0
        for j in range(i + 1, n + 1):
            x2, y2, r2 = pts[j - 1, 0], pts[j - 1, 1], rho
            cnt, ax_, ay_, bx_, by_ = _circle_circle(x1, y1, r1, x2, y2, r2, atol)
            for c in range(cnt):
                px, py = (ax_, ay_) if c == 0 else (bx_, by_)
                D = D0
                if i != 0:
                    dep = R - hypot(px, py)
                    if dep < D:
                        D = dep
                    if not D > 0.0:
                        continue
                covered = False
                for pos in range(order.shape[0]):
                    q = order[pos]
                    k = q + 1
                    if k == i or k == j:  # noqa: SIM109
                        continue
                    sk = hypot(px - pts[q, 0], py - pts[q, 1]) - rho
                    if not sk > 0.0:
                        if pos:
                            for z in range(pos, 0, -1):
                                order[z] = order[z - 1]
                            order[0] = q
                        covered = True
                        break
                    if sk < D:
                        D = sk
                if covered:
                    continue
                bx = s1 * (px - x1) / r1 + (px - x2) / r2
                by = s1 * (py - y1) / r1 + (py - y2) / r2
                nb = hypot(bx, by)
                if nb > 1e-9:
                    found, wx, wy = _probe(
                        pts, t, up, ue, rc, disk, tol, px, py, D, bx / nb, by / nb
                    )
                    if found:
                        return True, wx, wy
    return False, 0.0, 0.0


@numba.njit(cache=True)
def _box_candidate(
    pts: np.ndarray,
    order: np.ndarray,
    t: int,
    up: float,
    ue: float,
    rc: float,
    tol: float,
    R: float,
    h: float,
    px: float,
    py: float,
    ka: int,
    kb: int,
    bx: float,
    by: float,
) -> tuple[bool, float, float]:
    """``_Level.candidate`` in the box norm."""
    disk = pts.shape[0] < 0  # False, typed bool (a literal would compile the callees once more)
    D = _clear(pts, order, R, h, rc, rc, disk, px, py, ka, kb)
    if D != D:
        return False, 0.0, 0.0
    return _probe(pts, t, up, ue, rc, disk, tol, px, py, D, bx, by)


@numba.njit(cache=True)
def _box_shapes(
    pts: np.ndarray,
    R: float,
    h: float,
    rc: float,
    atol: float,
    arcs: np.ndarray,
    arck: np.ndarray,
    edges: np.ndarray,
    ek: np.ndarray,
    ne: np.ndarray,
) -> int:
    """The arcs and edges of ``_Level._box_crossings`` into the arrays; the number of arcs.

    ``arcs``: rows ``x, y, s_x, s_y`` (owners in ``arck``); ``edges[e]``: rows ``fixed,
    lo, hi, sign`` (owners in ``ek[e]``, counts in ``ne``), ``e`` 0 horizontal, 1 vertical.
    """
    n = pts.shape[0]
    lim = R + atol
    ext = h + rc
    na = 0
    for e in range(2):
        edges[e, 0, 0] = R
        edges[e, 0, 1] = -R
        edges[e, 0, 2] = R
        edges[e, 0, 3] = -1.0
        edges[e, 1, 0] = -R
        edges[e, 1, 1] = -R
        edges[e, 1, 2] = R
        edges[e, 1, 3] = 1.0
        ek[e, 0] = 0
        ek[e, 1] = 0
        ne[e] = 2
    rca = rc + atol
    for i in range(n):
        k = i + 1
        cx = pts[i, 0]
        cy = pts[i, 1]
        for qd in range(4):
            sx = _QX[qd]
            sy = _QY[qd]
            ax = cx + sx * h
            ay = cy + sy * h
            qx = abs(ax) - R
            qy = abs(ay) - R
            if qx > 0.0:
                if qx > rca or hypot(qx, qy if qy > 0.0 else 0.0) > rca:
                    continue
            elif qy > 0.0 and (qy > rca or hypot(0.0, qy) > rca):
                continue
            arcs[na, 0] = ax
            arcs[na, 1] = ay
            arcs[na, 2] = sx
            arcs[na, 3] = sy
            arck[na] = k
            na += 1
        for sg in range(2):
            sgn = 1.0 if sg == 0 else -1.0
            y = cy + sgn * ext
            if abs(y) <= lim and cx - h <= lim and cx + h >= -lim:
                m = ne[0]
                edges[0, m, 0] = y
                edges[0, m, 1] = cx - h
                edges[0, m, 2] = cx + h
                edges[0, m, 3] = sgn
                ek[0, m] = k
                ne[0] = m + 1
            x = cx + sgn * ext
            if abs(x) <= lim and cy - h <= lim and cy + h >= -lim:
                m = ne[1]
                edges[1, m, 0] = x
                edges[1, m, 1] = cy - h
                edges[1, m, 2] = cy + h
                edges[1, m, 3] = sgn
                ek[1, m] = k
                ne[1] = m + 1
    return na


@numba.njit(cache=True)
def _box_arc_arc(
    pts: np.ndarray,
    order: np.ndarray,
    t: int,
    up: float,
    ue: float,
    rc: float,
    tol: float,
    atol: float,
    R: float,
    h: float,
    arcs: np.ndarray,
    arck: np.ndarray,
    na: int,
) -> tuple[bool, float, float]:
    """The arc x arc crossings of ``_Level._box_crossings``, each tried in turn."""
    lim = R + atol
    cut = (rc + rc + atol) * (1.0 + 1e-9)
    for i in range(na):
        x1 = arcs[i, 0]
        y1 = arcs[i, 1]
        sx1 = arcs[i, 2]
        sy1 = arcs[i, 3]
        k1 = arck[i]
        for j in range(i + 1, na):
            x2 = arcs[j, 0]
            y2 = arcs[j, 1]
            k2 = arck[j]
            if k1 == k2 or abs(x2 - x1) > cut or abs(y2 - y1) > cut:
                continue
            sx2 = arcs[j, 2]
            sy2 = arcs[j, 3]
            cnt, pax, pay, pbx, pby = _circle_circle(x1, y1, rc, x2, y2, rc, atol)
            for c in range(cnt):
                px = pax if c == 0 else pbx
                py = pay if c == 0 else pby
                if (
                    abs(px) > lim
                    or abs(py) > lim
                    or (px - x1) * sx1 < -atol
                    or (py - y1) * sy1 < -atol
                    or (px - x2) * sx2 < -atol
                    or (py - y2) * sy2 < -atol
                ):
                    continue
                bx = px - x1 + px - x2
                by = py - y1 + py - y2
                nb = hypot(bx, by)
                if nb > 1e-9 * rc:
                    found, wx, wy = _box_candidate(
                        pts, order, t, up, ue, rc, tol, R, h, px, py, k1, k2, bx / nb, by / nb
                    )
                    if found:
                        return True, wx, wy
    return False, 0.0, 0.0


@numba.njit(cache=True)
def _box_arc_edge(
    pts: np.ndarray,
    order: np.ndarray,
    t: int,
    up: float,
    ue: float,
    rc: float,
    tol: float,
    atol: float,
    R: float,
    h: float,
    arcs: np.ndarray,
    arck: np.ndarray,
    na: int,
    edges: np.ndarray,
    ek: np.ndarray,
    ne: np.ndarray,
) -> tuple[bool, float, float]:
    """The arc x edge crossings of ``_Level._box_crossings``, each tried in turn."""
    lim = R + atol
    for i in range(na):
        ax = arcs[i, 0]
        ay = arcs[i, 1]
        sx = arcs[i, 2]
        sy = arcs[i, 3]
        ka = arck[i]
        for e in range(2):
            horizontal = e == 0
            cf = ay if horizontal else ax
            cv = ax if horizontal else ay
            sv = sx if horizontal else sy
            sf = sy if horizontal else sx
            for m in range(ne[e]):
                fixed = edges[e, m, 0]
                k = ek[e, m]
                off = fixed - cf
                if k == ka or off * sf < -atol:
                    continue
                disc = rc * rc - off * off
                if disc < -2.0 * rc * atol:
                    continue
                root = math.sqrt(_pymax(disc, 0.0))
                var = cv + sv * root
                if not (edges[e, m, 1] - atol <= var <= edges[e, m, 2] + atol and abs(var) <= lim):
                    continue
                sgn = edges[e, m, 3]
                px = var if horizontal else fixed
                py = fixed if horizontal else var
                bx = (px - ax) / rc + (0.0 if horizontal else sgn)
                by = (py - ay) / rc + (sgn if horizontal else 0.0)
                nb = hypot(bx, by)
                if nb > 1e-9:
                    found, wx, wy = _box_candidate(
                        pts, order, t, up, ue, rc, tol, R, h, px, py, ka, k, bx / nb, by / nb
                    )
                    if found:
                        return True, wx, wy
    return False, 0.0, 0.0


@numba.njit(cache=True)
def _box_edge_edge(
    pts: np.ndarray,
    order: np.ndarray,
    t: int,
    up: float,
    ue: float,
    rc: float,
    tol: float,
    atol: float,
    R: float,
    h: float,
    edges: np.ndarray,
    ek: np.ndarray,
    ne: np.ndarray,
) -> tuple[bool, float, float]:
    """The horizontal x vertical edge crossings of ``_Level._box_crossings``."""
    for a in range(ne[0]):
        y = edges[0, a, 0]
        hlo = edges[0, a, 1]
        hhi = edges[0, a, 2]
        hsg = edges[0, a, 3]
        hk = ek[0, a]
        for b in range(ne[1]):
            x = edges[1, b, 0]
            vk = ek[1, b]
            if (
                hk != vk
                and hlo - atol <= x <= hhi + atol
                and edges[1, b, 1] - atol <= y <= edges[1, b, 2] + atol
            ):
                vsg = edges[1, b, 3]
                found, wx, wy = _box_candidate(
                    pts, order, t, up, ue, rc, tol, R, h, x, y, hk, vk,
                    vsg * _SQRT_HALF, hsg * _SQRT_HALF,
                )  # fmt: skip
                if found:
                    return True, wx, wy
    return False, 0.0, 0.0


@numba.njit(cache=True)
def _box_collinear(
    pts: np.ndarray,
    order: np.ndarray,
    t: int,
    up: float,
    ue: float,
    rc: float,
    tol: float,
    atol: float,
    R: float,
    h: float,
    edges: np.ndarray,
    ek: np.ndarray,
    ne: np.ndarray,
) -> tuple[bool, float, float]:
    """The end points of collinear overlapping edges of ``_Level._box_crossings``."""
    for e in range(2):
        horizontal = e == 0
        for i in range(ne[e]):
            for j in range(i + 1, ne[e]):
                if (
                    ek[e, i] == ek[e, j]
                    or abs(edges[e, i, 0] - edges[e, j, 0]) > atol
                    or edges[e, i, 3] != edges[e, j, 3]
                ):
                    continue
                for p in range(2):
                    f = i if p == 0 else j
                    s = j if p == 0 else i
                    for q in range(2):
                        end = edges[e, f, 1 + q]
                        if edges[e, s, 1] - atol <= end <= edges[e, s, 2] + atol:
                            fixed = edges[e, f, 0]
                            sgn = edges[e, f, 3]
                            px = end if horizontal else fixed
                            py = fixed if horizontal else end
                            bx = 0.0 if horizontal else sgn
                            by = sgn if horizontal else 0.0
                            found, wx, wy = _box_candidate(
                                pts, order, t, up, ue, rc, tol, R, h, px, py,
                                ek[e, f], ek[e, s], bx, by,
                            )  # fmt: skip
                            if found:
                                return True, wx, wy
    return False, 0.0, 0.0


@numba.njit(cache=True)
def _box_search(
    pts: np.ndarray,
    order: np.ndarray,
    t: int,
    up: float,
    ue: float,
    rc: float,
    tol: float,
    atol: float,
    R: float,
    h: float,
) -> tuple[bool, float, float]:
    """:meth:`_Level.candidate` on each of ``_Level._box_crossings``, in its order.

    In four parts (arc x arc, arc x edge, edge x edge, collinear edges), each its own
    kernel: the same candidates in the same order, and much less to compile than one body.
    """
    n = pts.shape[0]
    arcs = np.empty((4 * n, 4))
    arck = np.empty(4 * n, dtype=np.int64)
    edges = np.empty((2, 2 * n + 2, 4))
    ek = np.empty((2, 2 * n + 2), dtype=np.int64)
    ne = np.empty(2, dtype=np.int64)
    na = _box_shapes(pts, R, h, rc, atol, arcs, arck, edges, ek, ne)
    found, wx, wy = _box_arc_arc(pts, order, t, up, ue, rc, tol, atol, R, h, arcs, arck, na)
    if found:
        return True, wx, wy
    found, wx, wy = _box_arc_edge(
        pts, order, t, up, ue, rc, tol, atol, R, h, arcs, arck, na, edges, ek, ne
    )
    if found:
        return True, wx, wy
    found, wx, wy = _box_edge_edge(pts, order, t, up, ue, rc, tol, atol, R, h, edges, ek, ne)
    if found:
        return True, wx, wy
    return _box_collinear(pts, order, t, up, ue, rc, tol, atol, R, h, edges, ek, ne)


@numba.njit(cache=True)
def level_survivor(
    pts: np.ndarray, t: int, up: float, ue: float, rc: float, disk: bool, tol: float
) -> tuple[bool, float, float]:
    """``_level_survivor`` (``ue > 0``): ``(found, w_x, w_y)``."""
    if not disk and crosses_cover(pts, t * ue, t * up, rc, not disk):
        return False, 0.0, 0.0
    R, h = t * ue, t * up
    rho = h + rc if disk else rc
    atol = _ON_CURVE_RTOL * tol / _CLEARANCE_RTOL
    order = np.empty(pts.shape[0], dtype=np.int64)
    for i in range(pts.shape[0]):
        order[i] = i
    if disk:
        wx, wy = _to_velocity(R, 0.0, t, ue, disk)
        if _survives(pts, t, up, rc, disk, tol, wx, wy):
            return True, wx, wy
    else:
        for qd in range(4):
            wx, wy = _to_velocity(_QX[qd] * R, _QY[qd] * R, t, ue, disk)
            if _survives(pts, t, up, rc, disk, tol, wx, wy):
                return True, wx, wy
    top = h + rc
    for i in range(pts.shape[0]):
        k = i + 1
        px, py = pts[i, 0], pts[i, 1] + top
        D = _clear(pts, order, R, h, rc, rho, disk, px, py, k, k)
        if D == D:
            found, wx, wy = _probe(pts, t, up, ue, rc, disk, tol, px, py, D, 0.0, 1.0)
            if found:
                return True, wx, wy
    if disk:
        return _disk_search(pts, order, t, up, ue, rc, tol, atol, R, h, rho)
    return _box_search(pts, order, t, up, ue, rc, tol, atol, R, h)


# -- the whole solve -------------------------------------------------------------------------
@numba.njit(cache=True)
def solve(
    d: np.ndarray,
    up: float,
    ue_full: float,
    rc: float,
    disk: bool,
    horizon: int,
    has_hint: bool,
    hx: float,
    hy: float,
    refine_iters: int,
    samples_unit: np.ndarray,
    pattern_unit: np.ndarray,
    coarse_unit: np.ndarray,
    refine_pattern: np.ndarray,
    refine_scales: np.ndarray,
) -> tuple[int, int, float, float, np.ndarray, float, float, bool, float, int]:
    """``_solve`` after the captured-at-start case, on the offsets ``d = p - e``.

    ``samples_unit`` is ``_SAMPLES[norm]``, ``pattern_unit`` ``_HINT_PATTERN``,
    ``coarse_unit`` ``_SAMPLES_COARSE[norm]``, ``refine_pattern``
    ``_REFINE_PATTERN.reshape(-1, 2)`` and ``refine_scales`` ``_REFINE_SCALES``.

    Returns
    -------
    tuple
        ``(status, steps, w_x, w_y, binding, clearance, reach_time, horizon_reached,
        tolerance, tests)``; ``binding`` a 0/1 array over the pursuers (the fallback to
        :func:`numpy.argmin` already applied). ``status`` 1: a branch that is not ported
        was met (``u'_e`` not positive, or a masked box reach time), and the other fields
        are meaningless: the caller runs the reference.
    """
    n = d.shape[0]
    empty = np.zeros(n, dtype=np.int8)
    ue = _pymin(ue_full, up)
    if not ue > 0.0:
        return 1, 0, 0.0, 0.0, empty, 0.0, 0.0, False, 0.0, 0
    dmax = 0.0
    dmin = 0.0
    for i in range(n):
        r = hypot(d[i, 0], d[i, 1])
        dmax = r if i == 0 else _pymax(dmax, r)
        dmin = r if i == 0 else _pymin(dmin, r)
    if dmin <= rc:  # captured at the start: the reference's first branch
        return 1, 0, 0.0, 0.0, empty, 0.0, 0.0, False, 0.0, 0
    # exact duplicates once (dict.fromkeys: the first of equal pairs)
    keep = np.ones(n, dtype=np.bool_)
    nu = 0
    for i in range(n):
        for j in range(i):
            if keep[j] and d[j, 0] == d[i, 0] and d[j, 1] == d[i, 1]:
                keep[i] = False
                break
        if keep[i]:
            nu += 1
    pts = np.empty((nu, 2))
    m = 0
    for i in range(n):
        if keep[i]:
            pts[m, 0] = d[i, 0]
            pts[m, 1] = d[i, 1]
            m += 1
    cst = box_constants(pts, rc)
    # 1. sampled witness, refined
    if not has_hint:
        samples = np.empty((samples_unit.shape[0], 2))
        _scaled_into(samples, samples.shape[0] - samples_unit.shape[0], samples_unit, ue)  # 0
    else:
        mm = 1 + pattern_unit.shape[0]
        samples = np.empty((mm + coarse_unit.shape[0], 2))
        if not disk:
            h0x = _pymin(_pymax(hx, -ue), ue)
            h0y = _pymin(_pymax(hy, -ue), ue)
        else:
            h0x, h0y = hx, hy
            nh = math.hypot(h0x, h0y)  # _project: the C library's hypot, as np.hypot
            if nh > ue:
                h0x, h0y = h0x * (ue / nh), h0y * (ue / nh)
        samples[0, 0] = h0x
        samples[0, 1] = h0y
        for r in range(pattern_unit.shape[0]):  # h0 + ue * pattern, rounded twice
            samples[1 + r, 0] = h0x + ue * pattern_unit[r, 0]
            samples[1 + r, 1] = h0y + ue * pattern_unit[r, 1]
        _project_range(samples, mm - pattern_unit.shape[0], mm, ue, disk)  # rows 1:mm
        _scaled_into(samples, mm, coarse_unit, ue)
    ok, f = _phi(pts, cst, samples, up, rc, disk)
    if not ok:
        return 1, 0, 0.0, 0.0, empty, 0.0, 0.0, False, 0.0, 0
    k = _argmax(f)
    wx, wy, reach = samples[k, 0], samples[k, 1], f[k]
    ok, wx, wy, reach = refine(
        pts, cst, wx, wy, reach, up, ue, disk, rc, refine_iters, refine_pattern, refine_scales
    )
    if not ok:
        return 1, 0, 0.0, 0.0, empty, 0.0, 0.0, False, 0.0, 0
    if not math.isfinite(reach):
        lo = horizon
    else:
        c = np.ceil(reach)
        if c - 1.0 >= horizon:
            lo = horizon
        elif c - 1.0 <= 0.0:
            lo = 0
        else:
            lo = int(c) - 1
    rr = rc + dmax
    if not (
        lo <= 0 or clearance_min(d, wx, wy, lo, up, rc, disk) > _CLEARANCE_RTOL * (rr + lo * up)
    ):
        good = 0
        while lo - good > 1:
            mid = (good + lo) // 2
            if clearance_min(d, wx, wy, mid, up, rc, disk) > _CLEARANCE_RTOL * (rr + mid * up):
                good = mid
            else:
                lo = mid
        lo = good
    # 2.-3. exact level tests: gallop up from lo + 1, then bisect
    tests = 0
    from_probe = False
    hi = -1
    t, stride = lo + 1, 1
    while t <= horizon:
        tests += 1
        found, sx, sy = level_survivor(pts, t, up, ue, rc, disk, _CLEARANCE_RTOL * (rr + t * up))
        if not found:
            hi = t
            break
        lo, wx, wy, from_probe = t, sx, sy, True
        stride *= 2
        t = min(lo + stride, horizon) if lo < horizon else horizon + 1
    if hi >= 0:
        while hi - lo > 1:
            mid = (lo + hi) // 2
            tests += 1
            found, sx, sy = level_survivor(
                pts, mid, up, ue, rc, disk, _CLEARANCE_RTOL * (rr + mid * up)
            )
            if not found:
                hi = mid
            else:
                lo, wx, wy, from_probe = mid, sx, sy, True
    if from_probe:
        one = np.empty((1, 2))
        one[0, 0] = wx
        one[0, 1] = wy
        ok, f = _phi(pts, cst, one, up, rc, disk)
        if not ok:
            return 1, 0, 0.0, 0.0, empty, 0.0, 0.0, False, 0.0, 0
        reach = f[0]
        iters = max(refine_iters, _PROBE_REFINE_ITERS)
        ok, w2x, w2y, r2 = refine(
            pts, cst, wx, wy, reach, up, ue, disk, rc, iters, refine_pattern, refine_scales
        )
        if not ok:
            return 1, 0, 0.0, 0.0, empty, 0.0, 0.0, False, 0.0, 0
        if lo <= 0 or clearance_min(d, w2x, w2y, lo, up, rc, disk) > _CLEARANCE_RTOL * (
            rr + lo * up
        ):
            wx, wy, reach = w2x, w2y, r2
    steps = lo + 1
    reached = hi < 0
    clear = clearance_min(d, wx, wy, lo, up, rc, disk)
    binding = np.zeros(n, dtype=np.int8)
    if not reached:
        hit = clearance(d, wx, wy, steps, up, rc, disk)
        tb = _CLEARANCE_RTOL * (rr + steps * up)
        anyb = False
        for i in range(n):
            if hit[i] <= tb:
                binding[i] = 1
                anyb = True
        if not anyb:
            binding[_argmin(hit)] = 1
    return 0, steps, wx, wy, binding, clear, reach, reached, _CLEARANCE_RTOL * (rr + lo * up), tests


# -- many solves at once (the batched dominance evader) --------------------------------------
@numba.njit(cache=True)
def solve_many(
    D: np.ndarray,
    up: np.ndarray,
    ue_full: np.ndarray,
    rc: np.ndarray,
    disk: np.ndarray,
    horizon: np.ndarray,
    has_hint: np.ndarray,
    hint: np.ndarray,
    refine_iters: np.ndarray,
    samples_box: np.ndarray,
    samples_disk: np.ndarray,
    pattern_unit: np.ndarray,
    coarse_box: np.ndarray,
    coarse_disk: np.ndarray,
    refine_pattern: np.ndarray,
    refine_scales: np.ndarray,
) -> tuple[
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
]:
    """:func:`solve` on every row: ``D (n, N, 2)`` offsets, per-row scalars and hints.

    Row ``r`` is ``solve(D[r], up[r], ue_full[r], rc[r], disk[r], horizon[r],
    has_hint[r], hint[r, 0], hint[r, 1], refine_iters[r], ...)`` with the samples of its
    norm (``samples_box`` / ``coarse_box`` for the box, the ``_disk`` ones for the disk).

    Returns
    -------
    tuple
        ``(status, steps, w, binding, clearance, reach_time, horizon_reached, tolerance,
        tests)`` as arrays over the rows (``w (n, 2)``, ``binding (n, N)``); a row's fields
        are meaningless when its ``status`` is 1 (the caller runs the reference for it).
    """
    n = D.shape[0]
    N = D.shape[1]
    status = np.zeros(n, dtype=np.int8)
    steps = np.zeros(n, dtype=np.int64)
    w = np.zeros((n, 2))
    binding = np.zeros((n, N), dtype=np.int8)
    clear = np.zeros(n)
    reach = np.zeros(n)
    reached = np.zeros(n, dtype=np.bool_)
    tolv = np.zeros(n)
    tests = np.zeros(n, dtype=np.int64)
    d = np.empty((N, 2))
    for r in range(n):
        for i in range(N):
            d[i, 0] = D[r, i, 0]
            d[i, 1] = D[r, i, 1]
        if disk[r]:
            samples, coarse = samples_disk, coarse_disk
        else:
            samples, coarse = samples_box, coarse_box
        st, k, wx, wy, bind, c, a, hr, tv, nt = solve(
            d,
            up[r],
            ue_full[r],
            rc[r],
            disk[r],
            horizon[r],
            has_hint[r],
            hint[r, 0],
            hint[r, 1],
            refine_iters[r],
            samples,
            pattern_unit,
            coarse,
            refine_pattern,
            refine_scales,
        )
        status[r] = st
        if st:
            continue
        steps[r] = k
        w[r, 0] = wx
        w[r, 1] = wy
        for i in range(N):
            binding[r, i] = bind[i]
        clear[r] = c
        reach[r] = a
        reached[r] = hr
        tolv[r] = tv
        tests[r] = nt
    return status, steps, w, binding, clear, reach, reached, tolv, tests
