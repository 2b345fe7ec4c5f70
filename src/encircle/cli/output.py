"""Printing helpers shared by the commands (scenarios, episodes, partitions).

Angles are printed in degrees, always with the unit (``°``); the library itself returns
radians.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from encircle.errors import ValidationError
from encircle.metrics import guardians_by_frame
from encircle.scenario import Scenario
from encircle.viz.partitions import same_partition

if TYPE_CHECKING:
    from encircle.episode import Episode
    from encircle.partition import EGP

#: Help text of every ``--scenario`` option.
SCENARIO_HELP = "a built-in scenario name (see `encircle list`) or a TOML file (default: paper)"


def safe_name(text: str) -> str:
    """File-name-safe form of ``text`` (anything but letters, digits, ``.-_`` becomes ``_``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text)


def check_out_dir(path: str | Path, flag: str = "--out") -> Path:
    """``path`` as an output directory, checked before a command does any work.

    The directory need not exist (the command creates it), but neither it nor the nearest
    of its ancestors that exists may be a file: otherwise the command would play its games
    first and fail when it writes.

    Parameters
    ----------
    path : str or Path
        The option's value.
    flag : str
        The option's name, for the message.

    Returns
    -------
    Path
        ``Path(path)``.

    Raises
    ------
    ValidationError
        "{flag} '{path}' is a file, not a directory" (or "...: '{ancestor}' is a file, not
        a directory" for a file further up).
    """
    p = Path(path)
    existing = next((a for a in (p, *p.parents) if a.exists()), None)
    if existing is not None and not existing.is_dir():
        if existing == p:
            raise ValidationError(f"{flag} {str(p)!r} is a file, not a directory")
        raise ValidationError(f"{flag} {str(p)!r}: {str(existing)!r} is a file, not a directory")
    return p


def fmt_point(p: Any) -> str:
    """``(x, y)`` with ``%g`` numbers."""
    return "(" + ", ".join(f"{float(v):g}" for v in p) + ")"


def deg(rad: float) -> str:
    """An angle given in radians, printed in degrees with its unit."""
    return f"{math.degrees(rad):.1f}°"


def bearing(rad: float) -> str:
    """A direction given in radians, printed in degrees in ``[0°, 360°)`` with its unit.

    Rounded first, then wrapped: a direction a hair below 360° prints as ``0.0°``, never
    as ``360.0°``.
    """
    return f"{round(math.degrees(rad) % 360.0, 1) % 360.0:.1f}°"


def describe_scenario(sc: Scenario) -> str:
    """One line: N, the evader's start, speeds, capture radius, norm."""
    return (
        f"{sc.n_pursuers} pursuers, evader at {fmt_point(sc.evader)}, "
        f"u_p {sc.pursuer_speed:g}, u_e {sc.evader_speed:g}, r_c {sc.capture_radius:g}, "
        f"norm {sc.norm}"
    )


def print_scenario(sc: Scenario, out: TextIO) -> None:
    """Print the scenario line."""
    print(f"scenario {sc.name}: {describe_scenario(sc)}", file=out)


def lower_bound(sc: Scenario) -> int | None:
    """``encircle.capture_time_bound(sc).steps``, or None where its theorem does not apply.

    It needs one evader, single-integrator pursuers and no actuation noise (see
    :mod:`encircle.capture_bound`); the same rule as the sweeps' ``capture_bound`` column.
    """
    if sc.n_evaders != 1 or sc.double_integrator or float(sc.input_noise) != 0.0:
        return None
    from encircle.capture_bound import capture_time_bound

    return int(capture_time_bound(sc).steps)


def print_episode(ep: Episode, out: TextIO) -> None:
    """Print an episode's summary (outcome, margin, timing, EGP in degrees)."""
    print_scenario(ep.scenario, out)
    print(f"{ep.strategy} vs {ep.evader_policy} (seed {ep.seed}):", file=out)
    low = lower_bound(ep.scenario)
    if ep.captured:
        ratio = ""
        if low:
            ratio = (
                f" ({(ep.capture_step or 0) / low:.2f} x the capture-time lower bound {low}, "
                f"which holds against the best evader)"
            )
        print(f"  captured at step {ep.capture_step}{ratio}", file=out)
    else:
        bound = f" (capture-time lower bound {low})" if low is not None else ""
        print(f"  not captured in {ep.steps} steps{bound}", file=out)
    if ep.encirclement_kept:
        print(f"  encirclement kept (min hull margin {ep.min_hull_margin + 0.0:.3g})", file=out)
    else:
        print(
            f"  encirclement lost at step {ep.first_violation} "
            f"(min hull margin {ep.min_hull_margin + 0.0:.3g})",
            file=out,
        )
    ct = np.asarray(ep.compute_time) * 1e6
    if ct.size:
        print(
            f"  compute time per step: median {np.median(ct):.1f} µs, "
            f"p99 {np.percentile(ct, 99):.1f} µs ({ct.size} steps)",
            file=out,
        )
    delta = ep.scenario.encirclement_margin
    if delta > 0:
        verdict = "kept" if ep.margin_kept else "VIOLATED"
        print(
            f"  encirclement margin: achieved {ep.margin_achieved:.4g} "
            f"(required {delta:g}): {verdict}",
            file=out,
        )
    if "holds" in ep.info:
        print(
            f"  tube solves: {ep.solver_failures} fallbacks to the shifted/held plan, "
            f"{ep.rescued} rescued by the second backend, {ep.holds} designed holds",
            file=out,
        )
    egp = ep.info.get("egp")
    if isinstance(egp, dict) and egp.get("exists"):
        used = ep.info.get("partition")
        part = used if isinstance(used, dict) else egp
        same = part is egp or same_partition(part, egp)
        label = "EGP" if same else "partition (centred EGP)"
        widths = ", ".join(deg(w) for w in part["widths"])
        print(
            f"  {label}: start {deg(float(part['start']) % (2 * math.pi))}, widths {widths}",
            file=out,
        )
        guardians: list[int] = list(ep.info.get("guardians") or egp.get("pursuers") or [])
        moving = ep.info.get("guardian_rule") == "farthest"
        print(
            (
                "  guardians at t = 0 (sector: pursuer): "
                if moving
                else "  guardians (sector: pursuer): "
            )
            + ", ".join(f"{m}: P{i}" for m, i in enumerate(guardians)),
            file=out,
        )
        if moving:
            moved = list(ep.info.get("handovers") or [])
            refused = int(ep.info.get("handovers_refused") or 0)
            by_frame = guardians_by_frame(ep)
            final = by_frame[-1].tolist() if by_frame is not None else list(guardians)
            line = f"  guardian rule farthest (Algorithm 2): {len(moved)} handovers"
            if moved:
                line += ", at the end " + ", ".join(f"{m}: P{i}" for m, i in enumerate(final))
            if refused:
                line += f"; {refused} refused (the farther pursuer's tube could not start)"
            print(line, file=out)
        chasers: list[int] = list(ep.info.get("chasers") or [])
        print(
            ("  chasers at t = 0: " if moving else "  chasers: ")
            + (", ".join(f"P{i}" for i in chasers) if chasers else "none"),
            file=out,
        )


def _guardian_angle(alpha: float, lo: float, width: float) -> str:
    """``angle A°`` of a guardian in the sector ``[lo, lo + width)``, visibly inside it.

    Angles are printed with one decimal; a guardian within that rounding of a ray (the EGP
    keeps it only ``ANGLE_MARGIN = 1e-6 rad`` inside) would print as on the ray or outside
    it, so its angle and that ray's are then printed with as many decimals as tell them
    apart, with its distance from the ray.
    """
    into = (alpha - lo) % (2 * math.pi)  # from the start ray, counter-clockwise
    gaps = {"start": into, "end": width - into}
    ray, gap = min(gaps.items(), key=lambda kv: kv[1])
    if math.degrees(gap) >= 0.05:
        return f"angle {bearing(alpha)}"
    # the ray's angle next to the guardian's (not wrapped apart from it at 0° / 360°)
    a_deg = math.degrees(alpha) % 360.0
    r_deg = a_deg - math.degrees(gap) if ray == "start" else a_deg + math.degrees(gap)
    decimals = 1
    while decimals < 12 and round(a_deg, decimals) == round(r_deg, decimals):
        decimals += 1
    side = "inside" if gap > 0 else "outside"
    return (
        f"angle {a_deg:.{decimals}f}°, {abs(math.degrees(gap)):.1e}° {side} "
        f"its {ray} ray at {r_deg:.{decimals}f}°"
    )


def print_partition(egp: EGP, sc: Scenario, sectors: int, out: TextIO) -> None:
    """Print an EGP sector by sector (angles in degrees), or why none exists."""
    if not egp.exists or egp.partition is None:
        print(f"no EGP with {sectors} sectors exists:", file=out)
        print(f"  {egp.reason}", file=out)
        return
    part = egp.partition
    M = part.n_sectors
    print(f"EGP with {M} sectors, start {bearing(part.start)}:", file=out)
    bounds = part.boundaries
    for m in range(M):
        i = int(egp.pursuers[m])
        lo = float(bounds[m]) % (2 * math.pi)
        width = float(part.widths[m])
        hi = (lo + width) % (2 * math.pi)
        d = sc.pursuers[i] - sc.evader
        alpha = math.atan2(float(d[1]), float(d[0])) % (2 * math.pi)
        print(
            f"  sector {m}: [{bearing(lo)}, {bearing(hi)})  width {deg(width)}  "
            f"pursuer P{i} at {fmt_point(sc.pursuers[i])} ({_guardian_angle(alpha, lo, width)})",
            file=out,
        )
    print(f"  widths sum to {deg(float(np.sum(part.widths)))}", file=out)
    pairs = part.widths + np.roll(part.widths, -1)
    holds = part.is_encirclement_guaranteed()
    print(
        f"  Theorem 1 (theta_m + theta_m+1 <= 180° for every m): "
        f"{'holds' if holds else 'FAILS'} (largest pair {deg(float(pairs.max()))})",
        file=out,
    )
