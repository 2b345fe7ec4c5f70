"""Exception hierarchy of encircle.

Every error the library raises on purpose derives from :class:`EncircleError` and is
defined in this module (the experiments' errors too), and each subclass also derives from
the matching built-in exception, so callers may catch either
``encircle.ScenarioError`` or plain ``ValueError``. Messages name the offending field and
value.
"""

from __future__ import annotations

__all__ = [
    "EncircleError",
    "ScenarioError",
    "ValidationError",
    "NoEGPError",
    "NotEncircledError",
    "StartsCapturedError",
    "InfeasibleError",
    "SolverError",
    "RegistryError",
    "EpisodeFormatError",
    "UsageError",
    "EncoderUnavailableError",
    "ConformanceError",
    "PlanError",
    "StoreError",
    "EpisodeError",
    "ExecutorError",
    "GuaranteeWarning",
]


class EncircleError(Exception):
    """Base class of every error raised by encircle."""


class ValidationError(EncircleError, ValueError):
    """An argument has the wrong shape, type or value (e.g. NaN)."""


class ScenarioError(ValidationError):
    """A scenario field, or a scenario file, is invalid."""


class NoEGPError(EncircleError, ValueError):
    """No encirclement guaranteed partition exists for the configuration."""


class NotEncircledError(NoEGPError, ValidationError):
    """The evader is not strictly inside the pursuers' convex hull where that is required.

    The most common reason why no EGP exists, so it is also a :class:`NoEGPError`
    (catching that catches both).
    """


class StartsCapturedError(ScenarioError):
    """A scenario's evader is captured at ``t = 0``: there is no game to play."""


class InfeasibleError(EncircleError, RuntimeError):
    """A tube MPC problem is infeasible at initialisation (the guarantee cannot start)."""


class SolverError(EncircleError, RuntimeError):
    """The QP solver failed and no safe fallback was available."""


class RegistryError(EncircleError, KeyError):
    """A name is not registered; the message lists the registered names."""

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0]) if self.args else ""


class EpisodeFormatError(EncircleError, ValueError):
    """An episode file is malformed or of an unknown schema version."""


class UsageError(EncircleError, RuntimeError):
    """A component was used out of order (e.g. ``act`` before ``reset``)."""


class EncoderUnavailableError(EncircleError, RuntimeError):
    """An output format needs an external encoder (e.g. ffmpeg for MP4) that is missing."""


class ConformanceError(EncircleError, AssertionError):
    """A strategy or evader breaks its contract (:mod:`encircle.testing`)."""


class PlanError(ValidationError):
    """An experiment plan, or a plan file, is invalid (the message names field and value)."""


class StoreError(EncircleError, ValueError):
    """A results store cannot be used as asked (not a store, another plan, not resumed)."""


class EpisodeError(EncircleError, RuntimeError):
    """An episode raised an error that is not a recorded outcome (bad plan or a bug)."""


class ExecutorError(EncircleError, RuntimeError):
    """An executor could not start or lost its workers."""


class GuaranteeWarning(UserWarning):
    """The observations left the game's model, so a strategy's guarantee no longer holds.

    Issued (once per episode) by egp-tmpc when the observed evader moved farther between
    two consecutive steps than its speed bound allows (plus twice the position noise):
    a teleport, a sensor glitch, or observations of another game. The strategy keeps
    answering with valid inputs (its fallbacks are counted in ``solver_failures``), but
    Theorem 1's encirclement is owed only to games that follow the model. A warning, not
    an error: a controller on a robot must keep answering.
    """
