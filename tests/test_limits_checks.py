"""The checks of :class:`encircle.Limits` (``__post_init__``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import encircle
from encircle.errors import ValidationError
from encircle.scenario import Limits
from encircle.sets import InputSet

U = InputSet(1.1, "inf")
W = InputSet(1.0, "inf")
LENGTHS = ("capture_radius", "encirclement_margin", "position_noise", "input_noise")


def _limits(**kw):
    args = {"pursuer": U, "evader": W, "capture_radius": 5.0}
    args.update(kw)
    return Limits(**args)


@pytest.mark.parametrize(
    ("kw", "field", "value"),
    [
        ({"capture_radius": -1.0}, "capture_radius must be > 0", "-1.0"),
        ({"capture_radius": 0.0}, "capture_radius must be > 0", "0.0"),  # as Scenario
        ({"capture_radius": math.nan}, "capture_radius must be finite", "nan"),
        ({"capture_radius": math.inf}, "capture_radius must be finite", "inf"),
        ({"capture_radius": "x"}, "capture_radius must be a real number", "'x'"),
        ({"capture_radius": True}, "capture_radius must be a real number", "True"),
        ({"capture_radius": np.bool_(True)}, "capture_radius must be a real number", "True"),
        ({"capture_radius": None}, "capture_radius must be a real number", "None"),
        ({"capture_radius": 1j}, "capture_radius must be a real number", "1j"),
        ({"encirclement_margin": -0.5}, "encirclement_margin must be >= 0", "-0.5"),
        ({"encirclement_margin": math.nan}, "encirclement_margin must be finite", "nan"),
        ({"position_noise": -1e-9}, "position_noise must be >= 0", "-1e-09"),
        ({"position_noise": False}, "position_noise must be a real number", "False"),
        ({"input_noise": math.inf}, "input_noise must be finite", "inf"),
        ({"input_noise": "0"}, "input_noise must be a real number", "'0'"),
        ({"accel_limit": 0.0}, "accel_limit must be > 0", "0.0"),
        ({"accel_limit": -2}, "accel_limit must be > 0", "-2"),
        ({"accel_limit": math.nan}, "accel_limit must be finite", "nan"),
        ({"accel_limit": True}, "accel_limit must be a real number", "True"),
        ({"pursuer": 1.1}, "pursuer must be an InputSet", "1.1"),
        ({"evader": None}, "evader must be an InputSet", "None"),
        ({"evader": InputSet(1.0, "2")}, "pursuer.norm and evader.norm must agree", "'2'"),
    ],
)
def test_bad_fields_are_refused_naming_the_field(kw, field, value):
    with pytest.raises(ValidationError) as info:
        _limits(**kw)
    msg = str(info.value)
    assert field in msg and value in msg, msg


def test_values_are_stored_as_given():
    lim = _limits(
        capture_radius=3,
        encirclement_margin=np.float64(0.25),
        position_noise=0,
        input_noise=np.int64(1),
        accel_limit=2,
    )
    assert type(lim.capture_radius) is int and lim.capture_radius == 3
    assert type(lim.encirclement_margin) is np.float64 and lim.encirclement_margin == 0.25
    assert type(lim.position_noise) is int and lim.position_noise == 0
    assert type(lim.input_noise) is np.int64 and lim.input_noise == 1
    assert type(lim.accel_limit) is int and lim.accel_limit == 2
    assert lim.pursuer is U and lim.evader is W and lim.norm == "inf"


def test_defaults_and_zero_lengths_are_accepted():
    lim = _limits(capture_radius=1e-300)
    assert (lim.encirclement_margin, lim.position_noise, lim.input_noise) == (0.0, 0.0, 0.0)
    assert lim.accel_limit is None
    zero = _limits(encirclement_margin=0.0, position_noise=0.0, input_noise=0.0)
    assert zero == lim.__class__(U, W, 5.0)
    # a standing evader (radius 0) is a valid input set
    assert _limits(evader=InputSet(0.0, "inf")).evader.radius == 0.0


@pytest.mark.parametrize("norm", ("inf", "2"))
def test_scenario_limits_are_unchanged(norm):
    sc = encircle.Scenario.paper().with_(
        norm=norm, encirclement_margin=0.5, position_noise=0.1, input_noise=0.05
    )
    lim = sc.limits
    assert lim == Limits(
        InputSet(sc.pursuer_speed, norm),
        InputSet(sc.evader_speed, norm),
        sc.capture_radius,
        0.5,
        0.1,
        0.05,
        None,
    )
    for key in LENGTHS:
        assert getattr(lim, key) is getattr(sc, key)  # the scenario's own floats


def test_replace_is_checked_too():
    import dataclasses

    with pytest.raises(ValidationError, match=r"input_noise must be >= 0, got -1\.0"):
        dataclasses.replace(_limits(), input_noise=-1.0)
