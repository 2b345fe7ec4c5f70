"""The partitions egp-tmpc held its guardians in, read from an episode's ``info``.

egp-tmpc records the EGP of Algorithm 1 (``info["egp"]``), the partition it holds its
guardians in at ``t = 0`` (``info["partition"]``: the centred boundaries of
:func:`~encircle.partition.centred_partition` by default) and the log of every partition
in force (``info["partitions"]``: that one with ``t = -1``, then each re-partition with
the step it was adopted at, in force from that step on). The plots, the animation, the
HTML viewer and the command line's summary read them through these two functions. No
matplotlib here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["held_partitions", "same_partition"]

#: Angles (radians) within this of each other are the same boundary.
ANGLE_TOL = 1e-9


def held_partitions(
    info: Mapping[str, Any], M: int
) -> list[tuple[int, float, NDArray[np.float64]]]:
    """``(first step, start, widths)`` of each partition in force, in step order.

    From ``info["partitions"]``, else ``info["partition"]`` (as the one of ``t = -1``);
    entries that are not finite ``M``-sector partitions, or are malformed, are skipped.
    ``[]`` when the episode records none (then the EGP's is the one drawn).
    """
    log = info.get("partitions")
    if not isinstance(log, list) or not log:
        held = info.get("partition")
        log = [{"t": -1, **held}] if isinstance(held, Mapping) else []
    out: list[tuple[int, float, NDArray[np.float64]]] = []
    for entry in log:
        if not isinstance(entry, Mapping):
            continue
        try:
            t = int(entry["t"])
            start = float(entry["start"])
            widths = np.asarray(entry["widths"], dtype=float).reshape(-1)
        except (KeyError, TypeError, ValueError):
            continue
        if widths.size == M and math.isfinite(start) and bool(np.all(np.isfinite(widths))):
            out.append((t, start, widths))
    out.sort(key=lambda p: p[0])
    return out


def same_partition(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Whether two partitions (``start``, ``widths``) have the same boundaries.

    The same number of sectors, the widths within :data:`ANGLE_TOL` and the starts within
    it modulo ``2 pi``.
    """
    wa = np.asarray(a["widths"], dtype=float).reshape(-1)
    wb = np.asarray(b["widths"], dtype=float).reshape(-1)
    if wa.size != wb.size:
        return False
    turn = math.remainder(float(a["start"]) - float(b["start"]), 2.0 * math.pi)
    return bool(np.all(np.abs(wa - wb) <= ANGLE_TOL)) and abs(turn) <= ANGLE_TOL
