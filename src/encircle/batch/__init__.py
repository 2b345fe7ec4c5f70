"""The batched game engine: thousands of episodes per second, equal to :func:`encircle.simulate`.

``simulate_batch(scenarios, strategy, evader, seeds)`` plays ``B`` episodes of the same
team size, strategy and evader kind in lock-step, as arrays of shape ``(B, N, 2)``, and
returns one :class:`~encircle.episode.Episode` per game, each the one
:func:`encircle.simulate` records for that scenario and seed (same capture step and
outcome, same positions and inputs bit for bit; only ``compute_time`` differs).
``simulate_batch_table`` plays the same games and returns their outcomes only
(:class:`BatchTable`), the cheap form for sweeps::

    import numpy as np
    import encircle
    from encircle.batch import simulate_batch, simulate_batch_table

    episodes = simulate_batch(encircle.Scenario.paper(), "egp-tmpc", "random", seeds=range(100))
    paper = encircle.Scenario.paper()
    table = simulate_batch_table(paper, "voronoi", "straight", seeds=range(1000))
    table.captured.mean(), table.episodes_per_second

Modules: :mod:`~encircle.batch.engine` (the loop and the results),
:mod:`~encircle.batch.strategies` and :mod:`~encircle.batch.evaders` (the built-in
policies on arrays, with per-episode scalar fallbacks for all others),
:mod:`~encircle.batch.cells` (the evader's Voronoi cell of many states),
:mod:`~encircle.batch.metrics` (hull margins of many states).
"""

from encircle.batch.engine import STATUSES, BatchTable, simulate_batch, simulate_batch_table
from encircle.batch.evaders import VECTORISED_EVADERS
from encircle.batch.strategies import VECTORISED_STRATEGIES

__all__ = [
    "STATUSES",
    "VECTORISED_EVADERS",
    "VECTORISED_STRATEGIES",
    "BatchTable",
    "simulate_batch",
    "simulate_batch_table",
]
