"""The evader's clipped Voronoi cell: encircle's clipping against SciPy (Qhull) and Shapely (GEOS).

Run from the repository root::

    python benchmarks/bench_voronoi_cell.py            # about a minute
    python benchmarks/bench_voronoi_cell.py --quick

Candidates, each computing ``V_e`` intersected with the virtual box (half-side ``b``, centred
on the evader) for the same inputs:

``encircle``
    :func:`encircle.voronoi_cells.evader_cell` (Sutherland-Hodgman clipping of the box by
    each bisector half-plane, evader-centred frame, explicit tolerances). Its time includes
    the edge owners and shared edges the Voronoi strategy needs; the others give vertices
    only, so their times are lower bounds for a replacement.
``qhull-halfspaces``
    :class:`scipy.spatial.HalfspaceIntersection` of the bisector and box half-planes, with
    the evader as the interior point, vertices ordered by angle (duplicates merged).
``qhull-voronoi``
    :class:`scipy.spatial.Voronoi` of the evader, the pursuers and the evader's four mirror
    images across the box sides (the module docstring's construction): the evader's region.
``shapely-voronoi``
    :func:`shapely.voronoi_polygons` (GEOS) of the evader and the pursuers, the evader's
    polygon intersected with the box (skipped when Shapely is not installed).

Reference (independent, exact): every intersection point of two of the constraint lines
(bisectors ``(p - e) . x <= (|p|^2 - |e|^2) / 2`` and box sides), in rational arithmetic
(:class:`fractions.Fraction` of the float inputs, so no rounding at all), kept when it
satisfies every constraint, deduplicated exactly; the cell is their convex hull. Reported
per candidate: failures (exceptions or no cell), the largest distance from a reference
vertex to the candidate's polygon boundary and back (Hausdorff, relative to the scene's
scale), vertex-count mismatches, and the relative area error.

Inputs: random pursuers (N = 5, 10, 20) around the evader (inside and outside their hull),
the states of a Voronoi-strategy episode of the paper scenario, and degenerate scenes
(coincident pursuers, three bisectors through one vertex, collinear pursuers, a pursuer on
the evader, a pursuer at the evader's mirror image, coordinates near 1e6).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from fractions import Fraction

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, HalfspaceIntersection, Voronoi

import encircle
from encircle import voronoi_cells as vc
from encircle.geometry import GEOM_RTOL
from encircle.voronoi_cells import DEFAULT_BOX_HALF_SIZE, evader_cell

try:
    import shapely
except ImportError:  # optional
    shapely = None

Array = NDArray[np.float64]
Method = Callable[[Array, Array, float], Array]


# -- candidates ----------------------------------------------------------------------------
def ours(e: Array, P: Array, b: float) -> Array:
    return evader_cell(e, P, b).vertices


def ours_clipping(e: Array, P: Array, b: float) -> Array:
    """Only the part of :func:`evader_cell` a library would replace: the clipped vertices.

    The same tolerance and the same clipping calls as ``evader_cell``, without input
    validation, edge owners, shared edges, canonical order and the result object, which a
    library-based version would need all the same.
    """
    rel = P - e
    absolute = max(float(np.abs(e).max()), float(np.abs(P).max()))
    local = max(1.0, b, float(np.abs(rel).max()))
    tol = GEOM_RTOL * local + vc.SUBTRACTION_ULPS * float(np.finfo(float).eps) * absolute
    poly = [(b, -b, vc.BOUNDARY), (b, b, vc.BOUNDARY), (-b, b, vc.BOUNDARY), (-b, -b, vc.BOUNDARY)]
    for i, (dx, dy) in enumerate(rel.tolist()):
        d = math.hypot(dx, dy)
        if d > vc.ON_EVADER_TOLS * tol:
            poly = vc._clip(poly, dx / d, dy / d, 0.5 * d, i, tol)
    return np.array([(x, y) for x, y, _ in poly]) + e


def _order(points: Array, centre: Array, tol: float) -> Array:
    ang = np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0])
    pts = points[np.argsort(ang, kind="stable")]
    keep = [pts[0]]
    for p in pts[1:]:
        if np.hypot(*(p - keep[-1])) > tol:
            keep.append(p)
    if len(keep) > 1 and np.hypot(*(keep[0] - keep[-1])) <= tol:
        keep.pop()
    return np.array(keep)


def qhull_halfspaces(e: Array, P: Array, b: float) -> Array:
    rel = P - e
    d2 = np.einsum("ij,ij->i", rel, rel)
    rows = [np.column_stack([rel, -0.5 * d2])[d2 > 0]]  # n . x - c <= 0
    rows.append(np.array([[1.0, 0, -b], [-1.0, 0, -b], [0, 1.0, -b], [0, -1.0, -b]]))
    hs = HalfspaceIntersection(np.vstack(rows), np.zeros(2))
    scale = max(1.0, b, float(np.abs(rel).max()))
    return _order(hs.intersections, np.zeros(2), 1e-12 * scale) + e


def qhull_voronoi(e: Array, P: Array, b: float) -> Array:
    mirrors = e + np.array([[2 * b, 0], [-2 * b, 0], [0, 2 * b], [0, -2 * b]])
    pts = np.vstack([e, P, mirrors])
    vor = Voronoi(pts)
    region = vor.regions[vor.point_region[0]]
    if not region or -1 in region:
        raise RuntimeError("unbounded region")
    vertices: Array = vor.vertices[region]
    return vertices


def shapely_voronoi(e: Array, P: Array, b: float) -> Array:
    assert shapely is not None
    box = shapely.box(e[0] - b, e[1] - b, e[0] + b, e[1] + b)
    pts = shapely.multipoints(np.vstack([e, P]))
    cells = shapely.voronoi_polygons(pts, extend_to=box)
    me = shapely.points(e)
    for cell in shapely.get_parts(cells):
        if cell.covers(me):
            clipped = cell.intersection(box)
            xy = np.asarray(clipped.exterior.coords)[:-1]
            return xy
    raise RuntimeError("no cell covers the evader")


# -- the exact reference --------------------------------------------------------------------
def exact_cell(e: Array, P: Array, b: float) -> list[tuple[Fraction, Fraction]]:
    ex, ey = Fraction(float(e[0])), Fraction(float(e[1]))
    fb = Fraction(float(b))
    lines: list[tuple[Fraction, Fraction, Fraction]] = []  # a x + c y <= r
    for px_, py_ in P:
        px, py = Fraction(float(px_)), Fraction(float(py_))
        a, c = px - ex, py - ey
        if a == 0 and c == 0:
            continue  # a pursuer on the evader has no bisector
        lines.append((a, c, (px * px + py * py - ex * ex - ey * ey) / 2))
    lines += [(Fraction(1), Fraction(0), ex + fb), (Fraction(-1), Fraction(0), fb - ex)]
    lines += [(Fraction(0), Fraction(1), ey + fb), (Fraction(0), Fraction(-1), fb - ey)]
    pts: set[tuple[Fraction, Fraction]] = set()
    for i in range(len(lines)):
        a1, c1, r1 = lines[i]
        for j in range(i + 1, len(lines)):
            a2, c2, r2 = lines[j]
            det = a1 * c2 - a2 * c1
            if det == 0:
                continue
            x = (r1 * c2 - r2 * c1) / det
            y = (a1 * r2 - a2 * r1) / det
            if all(a * x + c * y <= r for a, c, r in lines):
                pts.add((x, y))
    return sorted(pts)


def _exact_hull(points: list[tuple[Fraction, Fraction]]) -> list[tuple[Fraction, Fraction]]:
    """Counter-clockwise hull, collinear points dropped (monotone chain, exact)."""

    def cross(
        o: tuple[Fraction, Fraction], a: tuple[Fraction, Fraction], q: tuple[Fraction, Fraction]
    ) -> Fraction:
        return (a[0] - o[0]) * (q[1] - o[1]) - (a[1] - o[1]) * (q[0] - o[0])

    lower: list = []
    for p in points:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(points):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _area(poly: Array) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return float(0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))


def _point_to_boundary(points: Array, poly: Array) -> float:
    """Largest distance from ``points`` to the boundary of polygon ``poly``."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    worst = 0.0
    for p in points:
        t = np.clip(
            np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300),
            0,
            1,
        )
        d = np.hypot(*(a + t[:, None] * ab - p).T)
        worst = max(worst, float(d.min()))
    return worst


# -- inputs --------------------------------------------------------------------------------
def random_scenes(rng: np.random.Generator, n: int, count: int) -> list[tuple[Array, Array]]:
    scenes = []
    for k in range(count):
        e = rng.uniform(-50, 50, 2)
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        if k % 3 == 2:  # all on one side: the evader outside the hull, the box clips
            ang = rng.uniform(0, 0.8 * np.pi, n)
        r = rng.uniform(20, 140, n)
        P = e + np.column_stack([r * np.cos(ang), r * np.sin(ang)])
        scenes.append((e, P))
    return scenes


def lattice_scenes(rng: np.random.Generator, count: int) -> list[tuple[Array, Array]]:
    """Small integer lattices: coincident, collinear, cocircular points and pursuers on the
    evader abound (the property test's configurations)."""
    scenes = []
    for _ in range(count):
        n = int(rng.integers(1, 8))
        P = rng.integers(-3, 4, size=(n, 2)).astype(float)
        e = rng.integers(-3, 4, size=2).astype(float)
        scenes.append((e, P))
    return scenes


def episode_scenes() -> list[tuple[Array, Array]]:
    ep = encircle.simulate(encircle.Scenario.paper(), "voronoi", "widest-gap", seed=0)
    return [(ep.evader[t], ep.pursuers[t]) for t in range(0, ep.steps + 1)]


def degenerate_scenes() -> list[tuple[str, Array, Array, float]]:
    b = DEFAULT_BOX_HALF_SIZE
    e0 = np.zeros(2)
    square = np.array([[2.0, 0], [0, 2], [-2, 0], [0, -2]])
    return [
        ("coincident pursuers", e0, np.vstack([square, square[:1]]), b),
        ("three bisectors through a vertex", e0, np.vstack([square, [[2.0, 2.0]]]), b),
        ("collinear pursuers", e0, np.array([[1.0, 0], [2, 0], [-3, 0]]), b),
        ("pursuer on the evader", e0, np.vstack([square, [[0.0, 0.0]]]), b),
        ("pursuer at the mirror image", e0, np.array([[2 * b, 0], [0, 3.0], [-3, -3]]), b),
        ("near 1e6", np.array([1e6, -1e6]), np.array([1e6, -1e6]) + 3 * square, 10.0),
        ("tiny cell, large box", e0, 1e-6 * square, b),
    ]


# -- the comparison ------------------------------------------------------------------------
def compare(
    methods: dict[str, Method], scenes: list[tuple[Array, Array, float]]
) -> dict[str, dict[str, float]]:
    out = {name: {"fail": 0, "count": 0, "haus": 0.0, "area": 0.0} for name in methods}
    for e, P, b in scenes:
        ref_pts = _exact_hull(exact_cell(e, P, b))
        ref = np.array([[float(x), float(y)] for x, y in ref_pts])
        scale = max(1.0, b, float(np.abs(P - e).max()))
        for name, method in methods.items():
            try:
                got = np.asarray(method(e, P, b), dtype=float)
                if got.ndim != 2 or len(got) < 3:
                    raise RuntimeError("no polygon")
                got = got[ConvexHull(got).vertices] if len(got) > 3 else got
            except Exception:
                out[name]["fail"] += 1
                continue
            h = max(_point_to_boundary(ref, got), _point_to_boundary(got, ref)) / scale
            out[name]["haus"] = max(out[name]["haus"], h)
            out[name]["count"] += int(len(got) != len(ref))
            area_err = abs(_area(got) - _area(ref)) / max(_area(ref), 1e-300)
            out[name]["area"] = max(out[name]["area"], area_err)
    return out


def timing(
    methods: dict[str, Method], scenes: list[tuple[Array, Array]], b: float, repeat: int
) -> dict[str, float]:
    """CPU seconds per call, best of ``repeat``, the methods interleaved (a shared machine)."""
    best = dict.fromkeys(methods, math.inf)
    for _ in range(repeat):
        for name, method in methods.items():
            start = time.process_time()
            for e, P in scenes:
                method(e, P, b)
            best[name] = min(best[name], (time.process_time() - start) / len(scenes))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    count = 20 if args.quick else 100
    repeat = 3 if args.quick else 7
    rng = np.random.default_rng(12)
    methods: dict[str, Method] = {
        "encircle": ours,
        "qhull-halfspaces": qhull_halfspaces,
        "qhull-voronoi": qhull_voronoi,
    }
    if shapely is not None:
        methods["shapely-voronoi"] = shapely_voronoi
    else:
        print("shapely not installed: its rows are skipped (pip install shapely)")
    b = DEFAULT_BOX_HALF_SIZE

    print("exactness against the exact rational cell (worst case over the scenes)")
    groups: list[tuple[str, list[tuple[Array, Array, float]]]] = []
    for n in (5, 10, 20):
        groups.append((f"random N={n}", [(e, P, b) for e, P in random_scenes(rng, n, count)]))
    groups.append(
        (
            "lattices, box 4",
            [(e, P, 4.0) for e, P in lattice_scenes(rng, 5 * count)],
        )
    )
    groups.append(
        (
            "paper episode (voronoi)",
            [(e, P, b) for e, P in episode_scenes()[:: 1 if not args.quick else 5]],
        )
    )
    for label, e, P, box in degenerate_scenes():
        groups.append((label, [(e, P, box)]))
    print(
        f"  {'scenes':<40}{'method':<18}{'fail':>5}{'Hausdorff/scale':>17}"
        f"{'#vertex diff':>13}{'area rel err':>14}"
    )
    for label, scenes in groups:
        res = compare(methods, scenes)
        for name, r in res.items():
            print(
                f"  {label + f' ({len(scenes)})':<40}{name:<18}{int(r['fail']):>5}"
                f"{r['haus']:>17.1e}{int(r['count']):>13}{r['area']:>14.1e}"
            )

    print("\nspeed: CPU microseconds per call (best of repeats), one call per strategy step")
    timed: dict[str, Method] = {
        "encircle (EvaderCell)": ours,
        "encircle (clipping only)": ours_clipping,
    }
    timed.update({k: v for k, v in methods.items() if k != "encircle"})
    print("  " + "".join(f"{name:>26}" for name in ["N", *timed]))
    for n in (5, 10, 20):
        timed_scenes = random_scenes(np.random.default_rng(n), n, 200)
        best = timing(timed, timed_scenes, b, repeat)
        print("  " + f"{n:>26}" + "".join(f"{1e6 * best[name]:>26.1f}" for name in timed))


if __name__ == "__main__":
    main()
