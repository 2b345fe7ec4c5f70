"""``encircle egp`` prints sector bounds in [0°, 360°) and guardians visibly inside them.

The expectations are recomputed here from the pursuers' positions and the EGP of the library
(``find_egp``), not from the printing code: every printed bound is in ``[0, 360)``, each
printed guardian angle lies strictly inside its printed sector (compared on the printed
decimals, cyclically), and a guardian within one decimal's rounding of a ray has the ray
printed beside it.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import encircle
from encircle.cli import main

LINE = re.compile(
    r"sector (?P<m>\d+): \[(?P<lo>[\d.]+)°, (?P<hi>[\d.]+)°\).*?P(?P<i>\d+) at .*?"
    r"\(angle (?P<a>[\d.]+)°(?:, (?P<gap>[\d.e+-]+)° inside its (?P<ray>start|end) ray at "
    r"(?P<at>[\d.]+)°)?\)"
)


def _egp_lines(sectors: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> list[str]:
    code = main(["egp", "--sectors", str(sectors), "--out", str(tmp_path)])
    assert code == 0
    return [ln for ln in capsys.readouterr().out.splitlines() if ln.strip().startswith("sector")]


def _inside(a: float, lo: float, hi: float) -> bool:
    """``a`` strictly inside the counter-clockwise arc from ``lo`` to ``hi`` (degrees)."""
    return 0.0 < (a - lo) % 360.0 < (hi - lo) % 360.0


@pytest.mark.parametrize("sectors", [4, 5])  # the paper scenario has 5 pursuers
def test_every_guardian_prints_inside_its_sector(
    sectors: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = _egp_lines(sectors, tmp_path, capsys)
    assert len(lines) == sectors
    sc = encircle.Scenario.paper()
    egp = encircle.find_egp(sc.pursuers, sc.evader, sectors=sectors)
    for line in lines:
        g = LINE.search(line)
        assert g is not None, line
        lo, hi, a = float(g["lo"]), float(g["hi"]), float(g["a"])
        assert 0.0 <= lo < 360.0 and 0.0 <= hi < 360.0, line
        i = int(g["i"])
        assert i == int(egp.pursuers[int(g["m"])])
        d = sc.pursuers[i] - sc.evader
        true = math.degrees(math.atan2(float(d[1]), float(d[0]))) % 360.0
        assert a == pytest.approx(true, abs=0.06)
        if g["ray"] is None:
            assert _inside(a, lo, hi), line  # one decimal already shows it inside
        else:
            at = float(g["at"])
            ray = lo if g["ray"] == "start" else hi
            assert at == pytest.approx(ray, abs=0.06)
            # the printed decimals tell the guardian from its ray, on the inner side
            assert a != at
            assert (a - at) % 360.0 < 180.0 if g["ray"] == "start" else (at - a) % 360.0 < 180.0
            assert float(g["gap"]) == pytest.approx(math.degrees(1e-6), rel=0.05)


def test_the_five_sector_egp_of_the_paper_prints_wrapped_and_on_ray_guardians(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = _egp_lines(5, tmp_path, capsys)
    sc = encircle.Scenario.paper()
    egp = encircle.find_egp(sc.pursuers, sc.evader, sectors=5)
    assert egp.partition is not None
    starts = np.degrees(np.asarray(egp.partition.boundaries, dtype=float)) % 360.0
    # the last sector ends where the first starts, printed as such (not past 360°)
    assert f"[{starts[4]:.1f}°, {starts[0]:.1f}°)" in lines[4]
    assert "366.5" not in "".join(lines)
    # P0 (83.66°) is 1e-6 rad inside the end ray of sector 0, P2 (225°) inside the start of 3
    assert "P0" in lines[0] and "inside its end ray" in lines[0]
    assert "P2" in lines[3] and "inside its start ray" in lines[3]
    assert "angle 225.0°" not in lines[3]


def test_the_angle_text_of_a_guardian_far_from_its_rays_is_one_decimal() -> None:
    from encircle.cli.output import _guardian_angle

    assert _guardian_angle(math.radians(45.0), 0.0, math.pi / 2) == "angle 45.0°"
    # wrapped sector [350°, 20°): 5° is inside, far from both rays
    assert _guardian_angle(math.radians(5.0), math.radians(350.0), math.radians(30.0)) == (
        "angle 5.0°"
    )
    text = _guardian_angle(math.radians(20.0) - 1e-6, math.radians(350.0), math.radians(30.0))
    assert "inside its end ray at 20.0000°" in text and "19.9999°" in text


def test_bearings_round_then_wrap() -> None:
    from encircle.cli.output import bearing

    # a hair below 360 degrees is 0.0, never 360.0; negative directions wrap too
    assert bearing(2 * math.pi - 1e-5) == "0.0°"
    assert bearing(math.radians(359.94)) == "359.9°"
    assert bearing(-math.radians(90.0)) == "270.0°"
    assert bearing(math.radians(12.34)) == "12.3°"


def test_a_guardian_near_the_ray_at_zero_is_printed_beside_that_ray() -> None:
    from encircle.cli.output import _guardian_angle

    # the sector [270, 360): a guardian 1e-6 rad before its end ray at 360 = 0 degrees
    text = _guardian_angle(2 * math.pi - 1e-6, 1.5 * math.pi, 0.5 * math.pi)
    m = re.fullmatch(r"angle ([\d.]+)°, ([\d.e+-]+)° inside its end ray at ([\d.]+)°", text)
    assert m is not None, text
    a, gap, at = float(m[1]), float(m[2]), float(m[3])
    assert a < at  # the ray printed next to the guardian, not wrapped to 0
    assert gap == pytest.approx(math.degrees(1e-6), rel=0.05)


def test_a_partition_starting_just_below_360_prints_in_range(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the paper's pursuers rotated so that the EGP's first ray lies at about 359.97 degrees
    toml = tmp_path / "rot.toml"
    toml.write_text(
        'name = "rot"\n'
        "pursuers = [[90.55383892098904, -0.04750443738132404], [72.92071516954779, "
        "68.42930146627015], [-99.346648578019, 79.56282684970158], [-0.047504437381323816, "
        "-90.55383892098902], [19.92633504046139, 92.75204133524652]]\n"
        "evader = [0.0, 0.0]\npursuer_speed = 1.2\nevader_speed = 1.0\ncapture_radius = 5.0\n"
        'norm = "2"\n',
        encoding="utf-8",
    )
    for sectors in (4, 5):
        code = main(
            ["egp", "--scenario", str(toml), "--sectors", str(sectors), "--out", str(tmp_path)]
        )
        assert code == 0
        out = capsys.readouterr().out
        shown = [ln for ln in out.splitlines() if "sum to" not in ln]  # the widths' sum is 360
        assert not any("360.0°" in ln.replace("ray at 360.0", "") for ln in shown)
        starts = re.findall(r"start ([\d.]+)°", out)
        assert starts and all(0.0 <= float(s) < 360.0 for s in starts)
        for line in out.splitlines():
            hit = LINE.search(line)
            if hit is None:
                continue
            lo, hi, a = float(hit["lo"]), float(hit["hi"]), float(hit["a"])
            assert 0.0 <= lo < 360.0 and 0.0 <= hi < 360.0
            assert _inside(a, lo, hi) or hit["ray"] is not None
