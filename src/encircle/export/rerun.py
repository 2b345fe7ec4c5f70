"""Log an episode to a Rerun recording (``.rrd``) with ``rerun-sdk``.

:func:`to_rerun` writes one recording (application id ``"encircle"``, recording id made
from the scenario, strategy, evader and seed) on a sequence timeline ``"step"``
(``t = 0 .. T``; wall-clock log time is switched off, so only the game's clock is there).
Entities:

* ``world/pursuers`` and ``world/evader`` (``Points2D``): positions, labelled with the
  pursuer's index and role;
* ``world/inputs`` (``Arrows2D``): the inputs ``u(t)`` and ``w(t)`` for ``t < T`` (cleared
  at ``T``), scaled so that a full-speed move is 8 % of the arena long;
* ``world/hull``, ``world/guardians`` (with guardians), ``world/sectors`` (with an EGP:
  the boundary rays from the evader), ``world/capture`` (radius ``r_c``) (``LineStrips2D``);
* ``world/paths`` (``LineStrips2D``, static): the whole trajectories;
* ``metrics/hull_margin`` and ``metrics/distance_to_capture`` (``Scalars``):
  ``episode.hull_margin`` and ``nearest_distance - r_c``;
* ``episode`` (``TextDocument``, static): scenario, strategy, evader, seed and outcome.

Rerun's files carry row ids made at logging time, so two exports of the same episode hold
the same data but not the same bytes. Needs ``rerun-sdk`` (``pip install
"encircle[rerun]"``); without it :class:`~encircle.errors.EncoderUnavailableError` is raised.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from encircle.errors import EncoderUnavailableError
from encircle.export._scene import (
    CHASER_RGBA,
    EVADER_RGBA,
    GUARDIANS_RGBA,
    HULL_RGBA,
    PURSUER_RGBA,
    SECTOR_RGBA,
    circle_loop,
    hull_loop,
    output_path,
    scene_of,
    write_error,
)

__all__ = ["to_rerun", "TIMELINE", "APPLICATION_ID"]

TIMELINE = "step"
APPLICATION_ID = "encircle"
_INSTALL = 'Rerun export needs rerun-sdk: pip install "encircle[rerun]"'
_WHAT = "the Rerun recording"
_ARROW_FRACTION = 0.08


def _rgba8(c: tuple[float, float, float, float]) -> list[int]:
    return [round(255 * v) for v in c]


def to_rerun(episode: Any, path: str | Path) -> Path:
    """Write ``episode`` to a Rerun ``.rrd`` file; returns the path.

    Parameters
    ----------
    episode : Episode
        The episode to export.
    path : str or Path
        Output file (conventionally ``*.rrd``); missing parent folders are created.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    EncoderUnavailableError
        If ``rerun-sdk`` is not installed.
    ValidationError
        If ``episode`` is not an Episode; if ``path`` is not a file path, is a directory,
        or its folder cannot be created, checked before anything is written; or if the
        file cannot be created or written (no permission, a full disk). The message names
        the path: ``cannot write the Rerun recording to '...': ...``.
    """
    try:
        import rerun as rr
    except ImportError as exc:
        raise EncoderUnavailableError(_INSTALL) from exc

    scene = scene_of(episode)
    ep = episode
    out = output_path(path, _WHAT, ".rrd")  # before any work: nothing written on error
    side = scene.ray_length
    vmax = max(float(ep.scenario.pursuer_speed), float(ep.scenario.evader_speed))
    arrow_scale = _ARROW_FRACTION * side / vmax
    radius = 0.01 * side
    pursuers = np.asarray(ep.pursuers, dtype=float)
    evader = np.asarray(ep.evader, dtype=float)
    u_p = np.asarray(ep.pursuer_inputs, dtype=float)
    u_e = np.asarray(ep.evader_inputs, dtype=float)
    guardian_set = set(scene.guardians)
    colors = [
        _rgba8(PURSUER_RGBA if (i in guardian_set or not guardian_set) else CHASER_RGBA)
        for i in range(scene.n)
    ]
    labels = [f"{i}: {role}" for i, role in enumerate(scene.roles)]
    circle = circle_loop(scene.capture_radius)

    rec_id = f"{ep.scenario.name}-{ep.strategy}-{ep.evader_policy}-seed{ep.seed}"
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=rec_id, send_properties=False)
    rr.set_log_time_enabled(False, recording=rec)
    rr.set_log_tick_enabled(False, recording=rec)
    try:
        rec.save(out)
    except (OSError, RuntimeError) as exc:  # rerun-sdk raises RuntimeError for its I/O
        rec.disconnect()
        raise write_error(out, _WHAT, exc) from exc
    try:
        cap = (
            f"captured at step {ep.capture_step}"
            if ep.captured
            else f"not captured in {ep.steps} steps"
        )
        rec.log(
            "episode",
            rr.TextDocument(
                f"{ep.scenario.name}: {ep.strategy} vs {ep.evader_policy} (seed {ep.seed}): "
                f"{cap}; encirclement {'kept' if ep.encirclement_kept else 'lost'}; "
                f"r_c = {scene.capture_radius}; one step of the '{TIMELINE}' timeline is one "
                "step of eq. (1)."
            ),
            static=True,
        )
        paths = [pursuers[:, i, :] for i in range(scene.n)] + [evader]
        rec.log(
            "world/paths",
            rr.LineStrips2D(paths, colors=[*colors, _rgba8(EVADER_RGBA)], radii=0.2 * radius),
            static=True,
        )
        for t in range(scene.steps + 1):
            rr.set_time(TIMELINE, sequence=t, recording=rec)
            e = evader[t]
            rec.log(
                "world/pursuers",
                rr.Points2D(pursuers[t], colors=colors, labels=labels, radii=radius),
            )
            rec.log(
                "world/evader",
                rr.Points2D(e[None], colors=[_rgba8(EVADER_RGBA)], labels=["evader"], radii=radius),
            )
            if t < scene.steps:
                origins = np.vstack([pursuers[t], e[None]])
                vectors = np.vstack([u_p[t], u_e[t][None]]) * arrow_scale
                rec.log(
                    "world/inputs",
                    rr.Arrows2D(
                        origins=origins, vectors=vectors, colors=[*colors, _rgba8(EVADER_RGBA)]
                    ),
                )
            else:
                rec.log("world/inputs", rr.Clear(recursive=False))
            rec.log(
                "world/hull", rr.LineStrips2D([hull_loop(pursuers[t])], colors=[_rgba8(HULL_RGBA)])
            )
            if len(scene.guardians) >= 3:
                g = pursuers[t][scene.guardians_at(t)]
                rec.log(
                    "world/guardians",
                    rr.LineStrips2D([np.vstack([g, g[:1]])], colors=[_rgba8(GUARDIANS_RGBA)]),
                )
            if scene.boundary_angles:
                rays = [
                    np.array([e, e + side * np.array([math.cos(a), math.sin(a)])])
                    for a in scene.boundary_angles
                ]
                rec.log(
                    "world/sectors",
                    rr.LineStrips2D(
                        rays,
                        colors=[
                            _rgba8(SECTOR_RGBA[m % len(SECTOR_RGBA)]) for m in range(len(rays))
                        ],
                    ),
                )
            rec.log("world/capture", rr.LineStrips2D([circle + e], colors=[_rgba8(EVADER_RGBA)]))
            margin = float(ep.hull_margin[t])
            dist = float(ep.nearest_distance[t]) - scene.capture_radius
            rec.log("metrics/hull_margin", rr.Scalars(margin))
            rec.log("metrics/distance_to_capture", rr.Scalars(dist))
        rec.flush()
    except OSError as exc:
        raise write_error(out, _WHAT, exc) from exc
    finally:
        rec.disconnect()
    return out
