"""simulate(), Episode, persistence and determinism."""

from __future__ import annotations

import numpy as np
import pytest

from encircle import (
    EpisodeFormatError,
    RegistryError,
    Scenario,
    ValidationError,
    load_episode,
    simulate,
)
from encircle.strategies import DirectCharge


def test_episode_shapes_and_metrics() -> None:
    s = Scenario.paper()
    ep = simulate(s, "egp-tmpc", "straight", seed=0)
    T = ep.steps
    assert ep.pursuers.shape == (T + 1, 5, 2) and ep.evader.shape == (T + 1, 2)
    assert ep.pursuer_inputs.shape == (T, 5, 2) and ep.evader_inputs.shape == (T, 2)
    assert ep.compute_time.shape == (T,) and np.all(ep.compute_time > 0)
    np.testing.assert_array_equal(ep.pursuers[1:], ep.pursuers[:-1] + ep.pursuer_inputs)
    np.testing.assert_array_equal(ep.evader[1:], ep.evader[:-1] + ep.evader_inputs)
    assert ep.captured and ep.capture_step == T
    assert ep.nearest_distance[T] <= s.capture_radius < ep.nearest_distance[T - 1]
    assert ep.first_violation is None and ep.encirclement_kept


@pytest.mark.parametrize("strategy", ["egp-tmpc", "direct-charge"])
def test_same_seed_same_bits(strategy: str) -> None:
    s = Scenario.paper().with_(max_steps=150)
    a = simulate(s, strategy, "random", seed=42)
    b = simulate(s, strategy, "random", seed=42)
    c = simulate(s, strategy, "random", seed=43)
    for name in ("pursuers", "evader", "pursuer_inputs", "evader_inputs", "hull_margin"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.evader, c.evader)


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_save_load_round_trip(tmp_path, suffix: str) -> None:
    ep = simulate(Scenario.paper(), "egp-tmpc", "widest-gap", seed=3)
    path = ep.save(tmp_path / f"ep{suffix}")
    back = load_episode(path)
    assert back.scenario == ep.scenario
    assert (back.captured, back.capture_step, back.seed) == (ep.captured, ep.capture_step, 3)
    assert back.info == ep.info
    for name in ("pursuers", "evader", "pursuer_inputs", "encircled", "compute_time"):
        assert np.array_equal(getattr(back, name), getattr(ep, name))


def test_load_rejects_bad_files(tmp_path) -> None:
    bad = tmp_path / "x.json"
    bad.write_text('{"schema": "other"}')
    with pytest.raises(EpisodeFormatError, match="schema"):
        load_episode(bad)
    with pytest.raises(EpisodeFormatError):
        load_episode(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(EpisodeFormatError):
        load_episode(junk)


def test_user_callable_evader_is_clipped() -> None:
    s = Scenario.paper().with_(max_steps=20)
    ep = simulate(s, "direct-charge", lambda obs: np.array([100.0, -3.0]), seed=0)
    np.testing.assert_array_equal(ep.evader_inputs, np.tile([1.0, -1.0], (20, 1)))
    assert ep.evader_policy == "<lambda>"


def test_bad_components_are_reported() -> None:
    s = Scenario.paper().with_(max_steps=5)
    with pytest.raises(RegistryError, match="registered: direct-charge, egp-tmpc"):
        simulate(s, "nope", "straight")
    with pytest.raises(RegistryError, match="flee-nearest"):
        simulate(s, "egp-tmpc", "nope")
    with pytest.raises(ValidationError, match="non-finite"):
        simulate(s, "direct-charge", lambda obs: np.array([np.nan, 0.0]))
    with pytest.raises(ValidationError, match="shape"):
        simulate(s, "direct-charge", lambda obs: np.zeros(3))

    class TooFast(DirectCharge):
        name = "too-fast"

        def act(self, observation):  # type: ignore[no-untyped-def]
            return 2 * super().act(observation)

    with pytest.raises(ValidationError, match=r"too-fast.*outside U"):
        simulate(s, TooFast(), "straight")


def test_initially_captured() -> None:
    s = Scenario(pursuers=[[1, 0], [-10, 10], [-10, -10], [10, -10]], evader=[0, 0])
    ep = simulate(s, "egp-tmpc", "straight")
    assert ep.captured and ep.capture_step == 0 and ep.steps == 0


def test_random_bytes_are_not_an_episode_and_get_no_unpickling_advice(tmp_path) -> None:
    import numpy as np
    import pytest

    from encircle.episode import load_episode
    from encircle.errors import EpisodeFormatError

    p = tmp_path / "random.npz"
    p.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(EpisodeFormatError) as info:
        load_episode(p)
    assert "allow_pickle" not in str(info.value) and "unsafely" not in str(info.value)
