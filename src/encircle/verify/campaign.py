"""The guarantee campaign: many random encircled starts, every evader, counted outcomes.

Random encircled starts (:func:`sample_encircled_start`)
--------------------------------------------------------
Pursuers uniform in ``[-arena, arena]^2``; the evader either uniform in the same box, or
(with probability ``near_edge``) at a uniform point of the middle half of a random hull
edge moved inward by a distance uniform in ``(0, 2 u_e]`` -- one or two evader steps from
escaping. A draw is rejected and redrawn unless (a) the evader is strictly inside the hull,
(b) no pursuer is within ``r_c``, (c) an EGP with ``sectors`` sectors exists and (d) every
guardian's tube QP is feasible at ``t = 0`` (egp-tmpc's ``reset`` succeeds): the
preconditions of the guarantee.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from encircle._validate import as_int, as_positive
from encircle.errors import ValidationError
from encircle.evaders import EVADERS
from encircle.experiments.families import sample_encircled_start
from encircle.verify.falsifier import falsify

__all__ = ["sample_encircled_start", "GuaranteeReport", "check_guarantee"]

# -- the guarantee check over many random starts -------------------------------------------


@dataclass(frozen=True, eq=False)
class GuaranteeReport:
    """Counts of :func:`check_guarantee`: the evidence that encirclement is never lost.

    Attributes
    ----------
    strategy : str
    norm : str
    seed : int
    starts : int
        Random encircled starts played (:func:`sample_encircled_start`).
    episodes : int
        Rollouts over all starts (library evaders and falsifier).
    violations : int
        Rollouts that lost encirclement before capture (the guarantee says 0).
    worst_margin : float
        Smallest hull margin (up to capture) over all rollouts.
    never_captured : int
        Rollouts not captured within ``max_steps``.
    longest_survival : int
        Largest capture step (or ``max_steps``) over all rollouts: the empirical worst case.
    bounds_proven : int
        Starts for which :func:`capture_bound` proved a bound.
    bound_exceeded : int
        Rollouts that went on uncaptured past a proven bound (must be 0).
    solver_failures : int
        QP failures (fallback used) over all rollouts.
    seconds : float
        Wall time.
    evaders : tuple of str
        The library evaders played from every start (before the falsifier's own search).
    failures : tuple of dict
        One entry per start with a violation: ``index``, ``scenario`` (TOML fields),
        ``first_violation`` and ``evader_inputs``, enough to replay it.
    """

    strategy: str
    norm: str
    seed: int
    starts: int
    episodes: int
    violations: int
    worst_margin: float
    never_captured: int
    longest_survival: int
    bounds_proven: int
    bound_exceeded: int
    solver_failures: int
    seconds: float
    evaders: tuple[str, ...]
    failures: tuple[dict[str, Any], ...]

    def summary(self) -> str:
        """One line of counts."""
        return (
            f"{self.strategy}, {self.norm} norm, seed {self.seed}: {self.starts} random "
            f"encircled starts, {self.episodes} episodes, {self.violations} violations "
            f"(worst hull margin {self.worst_margin:.3g}); {self.never_captured} not captured "
            f"in time; longest survival {self.longest_survival} steps; proven bound on "
            f"{self.bounds_proven} starts, exceeded {self.bound_exceeded} times; solver "
            f"failures {self.solver_failures}; {self.seconds:.1f} s"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["evaders"] = list(self.evaders)
        d["failures"] = list(self.failures)
        return d


@dataclass(frozen=True)
class _TrialSpec:
    strategy: str
    norm: str
    seed: int
    index: int
    evaders: tuple[str, ...]
    extra_rollouts: int
    max_steps: int
    speed_ratios: tuple[float, float]
    n_pursuers: tuple[int, int]
    near_edge: float


def _trial(spec: _TrialSpec) -> dict[str, Any]:
    """One random start: sample it, then falsify (seeded by the library evaders)."""
    rng = np.random.default_rng([spec.seed, spec.index])
    ratio = float(rng.uniform(*spec.speed_ratios))
    n = int(rng.integers(spec.n_pursuers[0], spec.n_pursuers[1] + 1))
    scenario = sample_encircled_start(
        rng,
        norm=spec.norm,
        n_pursuers=n,
        speed_ratio=ratio,
        near_edge=spec.near_edge,
        max_steps=spec.max_steps,
    )
    r = falsify(
        scenario,
        spec.strategy,
        seed=spec.index,
        seed_evaders=spec.evaders,
        budget=len(spec.evaders) + spec.extra_rollouts,
        horizon_exhaustive=1 if spec.extra_rollouts else 0,
    )
    out: dict[str, Any] = {
        "episodes": r.rollouts,
        "violations": r.violations,
        "worst_margin": r.worst_margin,
        "never_captured": r.never_captured,
        "longest_survival": r.longest_survival,
        "bound_proven": bool(r.capture_bound.proven and r.capture_bound.steps is not None),
        "bound_exceeded": r.bound_exceeded,
        "solver_failures": r.solver_failures,
        "failure": None,
    }
    if r.violations:
        out["failure"] = {
            "index": spec.index,
            "scenario": scenario.to_dict(),
            "first_violation": r.first_violation,
            "evader_inputs": r.evader_inputs.tolist(),
        }
    return out


def check_guarantee(
    norm: str = "inf",
    starts: int = 30,
    *,
    strategy: str = "egp-tmpc",
    seed: int = 0,
    evaders: Sequence[str] | None = None,
    extra_rollouts: int = 12,
    max_steps: int = 300,
    speed_ratios: tuple[float, float] = (1.02, 1.5),
    n_pursuers: tuple[int, int] = (4, 7),
    near_edge: float = 0.5,
    workers: int = 1,
) -> GuaranteeReport:
    """Play many random encircled starts against adversaries and count violations.

    Start ``i`` is drawn by :func:`sample_encircled_start` from
    ``numpy.random.default_rng([seed, i])``, with ``u_p / u_e`` uniform in ``speed_ratios``
    and ``N`` uniform in ``n_pursuers`` (inclusive); from it every evader of ``evaders``
    is played closed loop and then :func:`falsify` spends ``extra_rollouts`` more rollouts
    (the 4 box corners or ``n_disk`` circle points for one step each, then cross-entropy).
    The counts do not depend on ``workers``.

    Parameters
    ----------
    norm : {"inf", "2"}
        Norm of the input sets.
    starts : int
        Number of random starts (>= 1).
    strategy : str
        A registered strategy name.
    seed : int
        Seed of the starts (>= 0).
    evaders : sequence of str, optional
        Library evaders played from every start; default every registered evader.
    extra_rollouts : int
        Falsifier rollouts per start beyond the evaders (>= 0).
    max_steps : int
        Step limit of every rollout.
    speed_ratios : (float, float)
        Range of ``u_p / u_e`` (both >= 1).
    n_pursuers : (int, int)
        Range of ``N`` (both >= 4).
    near_edge : float
        Probability of a start with the evader just inside a hull edge.
    workers : int
        Processes to use (>= 1); more than 1 uses a spawn-context process pool.

    Returns
    -------
    GuaranteeReport
    """
    n_starts = as_int(starts, "starts", minimum=1)
    seed = as_int(seed, "seed", minimum=0)
    extra = as_int(extra_rollouts, "extra_rollouts", minimum=0)
    steps = as_int(max_steps, "max_steps", minimum=1)
    n_workers = as_int(workers, "workers", minimum=1)
    if not isinstance(strategy, str):
        raise ValidationError(f"strategy must be a registered name, got {strategy!r}")
    from encircle.strategies import STRATEGIES

    STRATEGIES.get(strategy)
    names = tuple(EVADERS.names() if evaders is None else evaders)
    for name in names:
        EVADERS.get(name)
    if not names and not extra:
        raise ValidationError("evaders and extra_rollouts cannot both be empty")
    lo_r, hi_r = (as_positive(v, "speed_ratios") for v in speed_ratios)
    if not 1.0 <= lo_r <= hi_r:
        raise ValidationError(f"speed_ratios must satisfy 1 <= lo <= hi, got {speed_ratios!r}")
    lo_n, hi_n = (as_int(v, "n_pursuers", minimum=4) for v in n_pursuers)
    if lo_n > hi_n:
        raise ValidationError(f"n_pursuers must satisfy lo <= hi, got {n_pursuers!r}")
    specs = [
        _TrialSpec(
            strategy, norm, seed, i, names, extra, steps, (lo_r, hi_r), (lo_n, hi_n), near_edge
        )
        for i in range(n_starts)
    ]
    t0 = time.perf_counter()
    if n_workers == 1:
        results = [_trial(s) for s in specs]
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx) as pool:
            results = list(pool.map(_trial, specs, chunksize=max(1, n_starts // (8 * n_workers))))
    return GuaranteeReport(
        strategy=strategy,
        norm=norm,
        seed=seed,
        starts=n_starts,
        episodes=sum(r["episodes"] for r in results),
        violations=sum(r["violations"] for r in results),
        worst_margin=float(min(r["worst_margin"] for r in results)),
        never_captured=sum(r["never_captured"] for r in results),
        longest_survival=max(r["longest_survival"] for r in results),
        bounds_proven=sum(1 for r in results if r["bound_proven"]),
        bound_exceeded=sum(r["bound_exceeded"] for r in results),
        solver_failures=sum(r["solver_failures"] for r in results),
        seconds=time.perf_counter() - t0,
        evaders=names,
        failures=tuple(r["failure"] for r in results if r["failure"] is not None),
    )
