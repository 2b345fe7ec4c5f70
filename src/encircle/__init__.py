"""encircle: encirclement-guaranteed cooperative pursuit with tube MPC.

An implementation of C. Wang, H. Chen, J. Pan and W. Zhang, "Encirclement Guaranteed
Cooperative Pursuit with Robust Model Predictive Control", IROS 2021: the encirclement
guaranteed partition (EGP, Algorithm 1), the tube MPC of each sector (eq. TMPCOp) and the
pursuit framework that combines them (Algorithm 2), with baselines, evaders, simulation
and plots.

Quick start::

    import encircle
    ep = encircle.simulate(encircle.Scenario.paper(), "egp-tmpc", "widest-gap", seed=0)
    print(ep.summary())
"""

from encircle.batch import BatchTable, simulate_batch, simulate_batch_table
from encircle.capture_bound import CaptureTimeBound, capture_time_bound
from encircle.episode import Episode, load_episode
from encircle.errors import (
    EncircleError,
    EpisodeFormatError,
    InfeasibleError,
    NoEGPError,
    NotEncircledError,
    RegistryError,
    ScenarioError,
    SolverError,
    UsageError,
    ValidationError,
)
from encircle.evaders import EVADERS, make_evader
from encircle.geometry import hull_margin, is_captured, is_encircled
from encircle.observation import Observation
from encircle.partition import EGP, AnglePartition, find_egp, theorem1_holds
from encircle.scenario import Limits, Scenario, TubeSettings, load_scenario
from encircle.sets import InputSet
from encircle.simulate import simulate
from encircle.strategies import STRATEGIES, PursuitStrategy, make_strategy
from encircle.teams import TeamEpisode, load_team_episode, simulate_teams
from encircle.tube import SectorTube

__version__ = "0.1.0"

__all__ = [
    "EGP",
    "EVADERS",
    "STRATEGIES",
    "AnglePartition",
    "BatchTable",
    "CaptureTimeBound",
    "EncircleError",
    "Episode",
    "EpisodeFormatError",
    "InfeasibleError",
    "InputSet",
    "Limits",
    "NoEGPError",
    "NotEncircledError",
    "Observation",
    "PursuitStrategy",
    "RegistryError",
    "Scenario",
    "ScenarioError",
    "SectorTube",
    "SolverError",
    "TubeSettings",
    "UsageError",
    "ValidationError",
    "__version__",
    "capture_time_bound",
    "find_egp",
    "hull_margin",
    "is_captured",
    "is_encircled",
    "load_episode",
    "load_scenario",
    "make_evader",
    "make_strategy",
    "simulate",
    "simulate_teams",
    "TeamEpisode",
    "load_team_episode",
    "simulate_batch",
    "simulate_batch_table",
    "theorem1_holds",
]
