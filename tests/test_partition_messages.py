"""The "not encircled" reason of find_egp reads true: its two numbers are told apart."""

from __future__ import annotations

import re

from encircle.partition import find_egp


def _numbers(reason: str) -> list[str]:
    return re.findall(r"(\d[\d.e+-]*) (?:rad|°)", reason.replace("°", " °"))


def test_a_gap_of_pi_is_shown_above_its_limit():
    # collinear pursuers through the evader: the largest gap is pi, the limit pi - 2 margin
    egp = find_egp([[-10.0, 0.0], [10.0, 0.0], [20.0, 0.0], [-20.0, 0.0]], [0.0, 0.0], 4)
    assert egp.partition is None
    reason = egp.reason
    gap_rad, gap_deg, lim_rad, lim_deg = (float(x) for x in _numbers(reason))
    assert gap_rad > lim_rad and gap_deg > lim_deg, reason
