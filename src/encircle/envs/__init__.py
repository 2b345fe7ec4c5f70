"""Gymnasium and PettingZoo environments of the pursuit-evasion game (extra ``encircle[rl]``).

Importing this package registers two Gymnasium environments (``import encircle`` alone
imports neither Gymnasium nor PettingZoo)::

    import gymnasium
    import encircle.envs

    env = gymnasium.make("encircle/Evader-v0")                    # evader vs egp-tmpc
    env = gymnasium.make("encircle/Evader-v0", strategy="direct-charge", family="uniform")
    team = gymnasium.make("encircle/PursuerTeam-v0", evader="flee-nearest")

and provides the PettingZoo parallel environment (all pursuers and the evader as agents,
any subset driven by built-in policies)::

    from encircle.envs import parallel_env
    penv = parallel_env(strategy="egp-tmpc", scripted_pursuers=[0, 1, 2, 3])
    observations, infos = penv.reset(seed=0)      # agents: pursuer_4, evader

The game is the one :func:`encircle.simulate` plays (simultaneous moves by eq. (1),
capture by Definition 2, encirclement by Definition 1). Spaces, observation layout,
rewards, termination and seeding are documented in :mod:`encircle.envs.gymnasium_envs`,
:mod:`encircle.envs.pettingzoo_env` and ``docs/environments.md``; every environment passes
Gymnasium's ``check_env`` and PettingZoo's ``parallel_api_test``, ``api_test``,
``parallel_seed_test`` and ``seed_test`` (see ``tests/envs``).
"""

from __future__ import annotations

try:
    import gymnasium
    import pettingzoo  # noqa: F401  (checked here for a clear message)
except ImportError as exc:  # pragma: no cover - the rl extra is part of the test extra
    raise ImportError(
        f"encircle.envs needs Gymnasium and PettingZoo ({exc}); install the extra: "
        "pip install 'encircle[rl]'"
    ) from exc

from encircle.envs.game import (
    GameDriver,
    Rewards,
    StartsCapturedError,
    Transition,
    action_to_input,
    input_to_action,
    saturate_accels,
)
from encircle.envs.gymnasium_envs import OBS_BOUND, EvaderEnv, PursuerTeamEnv
from encircle.envs.pettingzoo_env import (
    EVADER,
    PursuitParallelEnv,
    env,
    parallel_env,
    pursuer_name,
)
from encircle.envs.render import RENDER_MODES, HeadlessRenderWarning, human_render_available
from encircle.envs.vector import EvaderVectorEnv

__all__ = [
    "EvaderVectorEnv",
    "HeadlessRenderWarning",
    "VECTOR_ENTRY_POINTS",
    "ENV_IDS",
    "EVADER",
    "OBS_BOUND",
    "RENDER_MODES",
    "EvaderEnv",
    "GameDriver",
    "PursuerTeamEnv",
    "PursuitParallelEnv",
    "Rewards",
    "StartsCapturedError",
    "Transition",
    "action_to_input",
    "env",
    "human_render_available",
    "input_to_action",
    "parallel_env",
    "pursuer_name",
    "register_envs",
    "saturate_accels",
]

#: The registered Gymnasium ids and their entry points.
ENV_IDS: dict[str, str] = {
    "encircle/Evader-v0": "encircle.envs.gymnasium_envs:EvaderEnv",
    "encircle/PursuerTeam-v0": "encircle.envs.gymnasium_envs:PursuerTeamEnv",
}


#: Vector entry points (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``):
#: the batched engine of :mod:`encircle.batch` behind one vector environment.
VECTOR_ENTRY_POINTS: dict[str, str] = {
    "encircle/Evader-v0": "encircle.envs.vector:EvaderVectorEnv",
}


def register_envs() -> None:
    """Register :data:`ENV_IDS` with Gymnasium (done at import; calling again is a no-op)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=entry_point,
                vector_entry_point=VECTOR_ENTRY_POINTS.get(env_id),
            )


register_envs()
