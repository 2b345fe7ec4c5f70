"""A batched error names the episode by its index in the caller's list.

Double-integrator scenarios of a batch are played by ``simulate`` one by one and the rest
as one batch; an error of the batch must still name the caller's index.
"""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from encircle.batch import simulate_batch


def test_an_error_names_the_callers_index_in_a_mixed_batch():
    base = encircle.Scenario.paper()
    di = base.with_(dynamics="double-integrator", accel_limit=0.3, pursuer_speed=1.2)
    off = 1.3e12  # refused by egp-tmpc: double precision cannot keep the tube's margin
    bad = base.with_(pursuers=np.array(base.pursuers) + off, evader=[off, off])
    with pytest.raises(encircle.ValidationError, match=r"^episode 2 \(seed 12\): positions"):
        simulate_batch([di, di, bad], "egp-tmpc", "straight", seeds=[10, 11, 12])
    with pytest.raises(encircle.ValidationError, match=r"^episode 1 \(seed 11\): positions"):
        simulate_batch([di, bad, di], "egp-tmpc", "straight", seeds=[10, 11, 12])
