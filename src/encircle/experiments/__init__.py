"""Experiments at scale: plans, scenario families, executors, the results store, reports.

The pieces, in the order a sweep uses them (do-mpc's plan -> sample -> analyse):

* :mod:`~encircle.experiments.plan`: a :class:`Plan` (TOML) is the product of axes
  (family, N, speed ratio, norm, strategy, evader) times a number of seeds; every episode
  has a stable id and derived seeds (:class:`EpisodeSpec`).
* :mod:`~encircle.experiments.families`: :func:`sample_scenario` draws initial states that
  satisfy the problem's precondition.
* :mod:`~encircle.experiments.executors`: :func:`run_sweep` plays the episodes the store
  lacks on a serial, process-pool or Dask executor, in batches of the batched engine
  (:func:`play_batch`, :mod:`encircle.batch`) by default.
* :mod:`~encircle.experiments.store`: the SQLite :class:`ResultStore` (crash-safe,
  resumable); :func:`load_results` gives a pandas DataFrame.
* :mod:`~encircle.experiments.analysis`: Wilson intervals, summary tables and the
  Markdown/HTML report (imports pandas and matplotlib; import it explicitly).

Command line: ``encircle sweep PLAN --out RESULTS`` and ``encircle report RESULTS``
(:mod:`~encircle.cli.experiments`). Importing this package imports neither pandas,
matplotlib nor Dask.
"""

from __future__ import annotations

from encircle.experiments.executors import (
    DaskExecutor,
    EpisodeError,
    Executor,
    ExecutorError,
    ProcessExecutor,
    SerialExecutor,
    SweepSummary,
    make_executor,
    play,
    play_batch,
    run_sweep,
)
from encircle.experiments.families import FAMILIES, MOVING_FAMILIES, sample_scenario
from encircle.experiments.plan import (
    Axes,
    EpisodeSpec,
    Plan,
    PlanError,
    builtin_plans,
    derive_seed,
    load_plan,
)
from encircle.experiments.store import (
    EpisodeResult,
    ResultStore,
    StoreError,
    load_results,
)

__all__ = [
    "FAMILIES",
    "MOVING_FAMILIES",
    "Axes",
    "DaskExecutor",
    "EpisodeError",
    "EpisodeResult",
    "EpisodeSpec",
    "Executor",
    "ExecutorError",
    "Plan",
    "PlanError",
    "ProcessExecutor",
    "ResultStore",
    "SerialExecutor",
    "StoreError",
    "SweepSummary",
    "builtin_plans",
    "derive_seed",
    "load_plan",
    "load_results",
    "make_executor",
    "play",
    "play_batch",
    "run_sweep",
    "sample_scenario",
]
