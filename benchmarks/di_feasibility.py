"""Tube sizes and the feasibility region of the double-integrator tube (one table per norm).

Run from the repository root::

    python -m benchmarks.di_feasibility

For ``pursuer_speed = 1.2``, ``accel_limit = 0.3``, ``evader_speed = 1`` and a 90-degree
sector (the cone ``{q : |q_x| <= q_y}``, apex at the evader), prints the error set's
extents and the tightened sets, then where :meth:`DITube.can_start` stops holding:

* the smallest distance from the evader, along the bisector, at which a guardian at rest
  can start;
* at distances 8 to 40 along the bisector, the largest initial speed (bisection to
  1e-4 on the speed, in the scenario's norm) for a velocity toward one boundary ray
  (perpendicular to it), along the bisector away from the evader, toward the evader, and
  parallel to the boundary ray.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from encircle.tube.double_integrator import DITube

U_P, A_MAX, U_E = 1.2, 0.3, 1.0
#: The sector {q : |q_x| <= q_y}: rows a with a . q <= 0.
SECTOR = np.array([[1.0, -1.0], [-1.0, -1.0]]) / math.sqrt(2.0)


def largest(ok: Callable[[float], bool], lo: float, hi: float, tol: float = 1e-4) -> float:
    """The largest x in [lo, hi] with ok(x), assuming ok is monotone (True then False)."""
    if not ok(lo):
        return float("nan")
    if ok(hi):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def main() -> None:
    for norm in ("inf", "2"):
        tube = DITube(SECTOR, pursuer_speed=U_P, accel_limit=A_MAX, evader_speed=U_E, norm=norm)
        F = tube.error_set
        print(f"== norm {norm}: u_p {U_P}, a_max {A_MAX}, u_e {U_E}, 90-degree sector ==")
        print(
            f"  poles {F.poles[0]:.4f} (double), gain k = {np.round(F.k, 5).tolist()}, "
            f"{F.terms} terms, certified Hausdorff distance to the mRPI <= "
            f"{F.hausdorff_bound:.3g}, invariance slack {F.invariance_slack:.3g}"
        )
        print(
            f"  error set: position extent {F.position_extent:.4f}, velocity extent "
            f"{F.velocity_extent:.6f}, feedback acceleration {F.feedback_accel:.4f}"
        )
        print(
            f"  tightened: sector rays moved in by {np.round(-tube.sector_bounds, 4).tolist()}, "
            f"nominal velocity within {tube.velocity_room:.6f}, nominal input within "
            f"{tube.input_room:.6f}"
        )
        bis = np.array([0.0, 1.0])

        def at_rest(d: float, t: DITube = tube, b: np.ndarray = bis) -> bool:
            return bool(t.can_start(-d * b).ok)

        d_min = -largest(at_rest, -200.0, 0.0, 1e-4)
        print(f"  at rest: can start from distance {d_min:.3f} along the bisector (nan: none)")
        dirs = {
            "toward a ray": SECTOR[0],  # a . v > 0: moving toward the boundary of row 0
            "away from the evader": bis,
            "toward the evader": -bis,
            "along a ray": np.array([1.0, 1.0]) / math.sqrt(2.0),
        }
        for d in (8.0, 10.0, 12.0, 15.0, 20.0, 30.0, 40.0):
            q = d * bis
            parts = []
            for name, u in dirs.items():
                unit = u / (np.abs(u).max() if norm == "inf" else np.linalg.norm(u))

                def moving(
                    sp: float, q: np.ndarray = q, unit: np.ndarray = unit, t: DITube = tube
                ) -> bool:
                    return bool(t.can_start(q, sp * unit).ok)

                s = largest(moving, 0.0, U_P)
                parts.append(f"{name} {s:.4f}")
            print(f"  d = {d:>4.0f}: largest start speed " + ", ".join(parts))


if __name__ == "__main__":
    main()
