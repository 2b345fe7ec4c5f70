"""Several evaders, each kept encircled by its own team.

:func:`simulate_teams` plays a game with ``E >= 1`` evaders (:mod:`encircle.teams.play`)
and returns a :class:`TeamEpisode` (:mod:`encircle.teams.episode`, file schema
``encircle.episode/2``). The split at ``t = 0`` is :mod:`encircle.assignment`, the rules of
the teams :mod:`encircle.multi`.
"""

from __future__ import annotations

from encircle.teams.episode import SCHEMA, TeamEpisode, load_team_episode
from encircle.teams.play import (
    ASSIGNMENTS,
    GUARANTEED_STRATEGIES,
    TEAM_STRATEGIES,
    nearest_groups,
    simulate_teams,
    split_pursuers,
    sub_scenario,
)

__all__ = [
    "simulate_teams",
    "TeamEpisode",
    "load_team_episode",
    "SCHEMA",
    "TEAM_STRATEGIES",
    "GUARANTEED_STRATEGIES",
    "ASSIGNMENTS",
    "split_pursuers",
    "nearest_groups",
    "sub_scenario",
]
