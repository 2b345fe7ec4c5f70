"""Export an episode to MCAP with Foxglove's message schemas (JSON encoding).

:func:`to_mcap` writes one message per step per topic, ``log_time = publish_time = t * DT``
with ``DT = 1 s`` (:data:`encircle.export._scene.DT`: the game is in steps; one step is
shown as one second), and a ``sequence`` number equal to the step. States ``t = 0 .. T``
are written, so every topic has ``T + 1`` messages. Positions are in a frame ``"world"``
(the game's plane, ``z = 0``), and ``/tf`` moves a frame ``"evader"`` with the evader, in
which the EGP sectors and the capture circle are drawn (``frame_locked``), as the paper's
evader-centred frame.

Topics
------
* ``/pursuers`` (``foxglove.PosesInFrame``): one pose per pursuer; the yaw is the heading
  of its input ``u(t)`` (0 at ``t = T``, where there is no input);
* ``/evader`` (``foxglove.PoseInFrame``): the evader's pose (yaw of ``w(t)``);
* ``/tf`` (``foxglove.FrameTransform``): ``world -> evader``;
* ``/markers/agents`` (``foxglove.SceneUpdate``): spheres, index and role labels, input
  arrows (a full-speed move is 8 % of the arena long);
* ``/markers/hull``: the convex hull of the pursuers (``LINE_LOOP``);
* ``/markers/guardians``: the guardians' polygon (only for episodes with guardians);
* ``/markers/sectors``: the EGP's boundary rays (``LINE_LIST``, only with an EGP);
* ``/markers/capture``: the capture circle of radius ``r_c`` (a 64-gon);
* ``/metrics`` (``encircle.Metrics``): hull margin, nearest distance, distance to capture,
  encircled, captured.

The JSON schemas (``encoding = "jsonschema"``) are written here from Foxglove's published
schema documentation (field names, types and enum values of ``foxglove.PosesInFrame``,
``PoseInFrame``, ``FrameTransform``, ``SceneUpdate`` and the primitives used); primitives
this exporter never writes (cubes, cylinders, triangles, models) are declared as arrays of
objects. A metadata record ``encircle.episode`` holds the scenario, strategy, evader, seed,
outcome and ``dt``. The same episode gives the same file, byte for byte (zstd chunks).
Non-finite metric values are written as JSON ``null``.

Needs the ``mcap`` package (``pip install "encircle[mcap]"``); without it
:class:`~encircle.errors.EncoderUnavailableError` is raised.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from encircle.errors import EncoderUnavailableError
from encircle.export._scene import (
    CHASER_RGBA,
    DT,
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
    yaw,
)

__all__ = ["to_mcap", "SCHEMAS", "TOPICS", "WORLD_FRAME", "EVADER_FRAME"]

WORLD_FRAME = "world"
EVADER_FRAME = "evader"
_INSTALL = 'MCAP export needs the mcap package: pip install "encircle[mcap]"'
_WHAT = "the MCAP file"

#: Input arrows: a full-speed move is drawn this fraction of the arena's side long.
_ARROW_FRACTION = 0.08
#: Agent spheres: diameter as a fraction of the arena's side.
_SPHERE_FRACTION = 0.02


# -- JSON schemas, after Foxglove's schema reference ----------------------------------------
def _number(desc: str) -> dict[str, Any]:
    return {"type": "number", "description": desc}


def _time(desc: str) -> dict[str, Any]:
    return {
        "type": "object",
        "title": "time",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "description": desc,
    }


def _duration(desc: str) -> dict[str, Any]:
    return {
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "description": desc,
    }


def _xyz(title: str, desc: str, what: str) -> dict[str, Any]:
    return {
        "title": title,
        "description": desc,
        "type": "object",
        "properties": {k: _number(f"{k} coordinate {what}") for k in "xyz"},
    }


def _vector3(desc: str) -> dict[str, Any]:
    return _xyz("foxglove.Vector3", desc, "length")


def _point3(desc: str) -> dict[str, Any]:
    return _xyz("foxglove.Point3", desc, "position")


def _quaternion(desc: str) -> dict[str, Any]:
    return {
        "title": "foxglove.Quaternion",
        "description": desc,
        "type": "object",
        "properties": {k: _number(f"{k} value") for k in "xyzw"},
    }


def _pose(desc: str) -> dict[str, Any]:
    return {
        "title": "foxglove.Pose",
        "description": desc,
        "type": "object",
        "properties": {
            "position": _vector3("Point denoting position in 3D space"),
            "orientation": _quaternion("Quaternion denoting orientation in 3D space"),
        },
    }


def _color(desc: str) -> dict[str, Any]:
    names = {"r": "Red", "g": "Green", "b": "Blue", "a": "Alpha"}
    return {
        "title": "foxglove.Color",
        "description": desc,
        "type": "object",
        "properties": {k: _number(f"{v} value between 0 and 1") for k, v in names.items()},
    }


def _enum(title: str, desc: str, values: list[tuple[str, int]]) -> dict[str, Any]:
    return {
        "title": title,
        "description": desc,
        "oneOf": [{"title": name, "const": value} for name, value in values],
    }


def _array(items: dict[str, Any], desc: str) -> dict[str, Any]:
    return {"type": "array", "items": items, "description": desc}


def _unused(desc: str) -> dict[str, Any]:
    return _array({"type": "object"}, f"{desc} (not written by encircle)")


def _line_primitive() -> dict[str, Any]:
    return {
        "title": "foxglove.LinePrimitive",
        "description": "A primitive representing a series of points connected by lines",
        "type": "object",
        "properties": {
            "type": _enum(
                "foxglove.LineType",
                "Drawing primitive to use for lines",
                [("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)],
            ),
            "pose": _pose("Origin of lines relative to reference frame"),
            "thickness": _number("Line thickness"),
            "scale_invariant": {
                "type": "boolean",
                "description": "Whether thickness is in screen pixels (true) or world units",
            },
            "points": _array(_point3("A point"), "Points along the line"),
            "color": _color("Solid color to use for the whole line"),
            "colors": _array(_color("A color"), "Per-point colors"),
            "indices": _array({"type": "integer", "minimum": 0}, "Indices into points"),
        },
    }


def _sphere_primitive() -> dict[str, Any]:
    return {
        "title": "foxglove.SpherePrimitive",
        "description": "A primitive representing a sphere or ellipsoid",
        "type": "object",
        "properties": {
            "pose": _pose("Position of the center of the sphere and orientation of the sphere"),
            "size": _vector3("Size (diameter) of the sphere along each axis"),
            "color": _color("Color of the sphere"),
        },
    }


def _arrow_primitive() -> dict[str, Any]:
    return {
        "title": "foxglove.ArrowPrimitive",
        "description": "A primitive representing an arrow",
        "type": "object",
        "properties": {
            "pose": _pose("Position of the arrow's tail and orientation of the arrow"),
            "shaft_length": _number("Length of the arrow shaft"),
            "shaft_diameter": _number("Diameter of the arrow shaft"),
            "head_length": _number("Length of the arrow head"),
            "head_diameter": _number("Diameter of the arrow head"),
            "color": _color("Color of the arrow"),
        },
    }


def _text_primitive() -> dict[str, Any]:
    return {
        "title": "foxglove.TextPrimitive",
        "description": "A primitive representing a text label",
        "type": "object",
        "properties": {
            "pose": _pose("Position of the center of the text box and orientation of the text"),
            "billboard": {"type": "boolean", "description": "Whether the text faces the camera"},
            "font_size": _number("Font size (height of one line of text)"),
            "scale_invariant": {
                "type": "boolean",
                "description": "Whether font_size is in screen pixels (true) or world units",
            },
            "color": _color("Color of the text"),
            "text": {"type": "string", "description": "Text"},
        },
    }


def _scene_entity() -> dict[str, Any]:
    return {
        "title": "foxglove.SceneEntity",
        "description": "A visual element in a 3D scene",
        "type": "object",
        "properties": {
            "timestamp": _time("Timestamp of the entity"),
            "frame_id": {"type": "string", "description": "Frame of reference"},
            "id": {"type": "string", "description": "Identifier for the entity"},
            "lifetime": _duration("Time after which the entity is removed; zero: never"),
            "frame_locked": {
                "type": "boolean",
                "description": "Whether the entity follows the frame given in frame_id",
            },
            "metadata": _array(
                {
                    "title": "foxglove.KeyValuePair",
                    "description": "A key with its associated value",
                    "type": "object",
                    "properties": {
                        "key": {"type": "string", "description": "Key"},
                        "value": {"type": "string", "description": "Value"},
                    },
                },
                "Additional user-provided metadata associated with the entity",
            ),
            "arrows": _array(_arrow_primitive(), "Arrow primitives"),
            "cubes": _unused("Cube primitives"),
            "spheres": _array(_sphere_primitive(), "Sphere primitives"),
            "cylinders": _unused("Cylinder primitives"),
            "lines": _array(_line_primitive(), "Line primitives"),
            "triangles": _unused("Triangle list primitives"),
            "texts": _array(_text_primitive(), "Text primitives"),
            "models": _unused("Model primitives"),
        },
    }


def _schemas() -> dict[str, dict[str, Any]]:
    frame = {"type": "string", "description": "Frame of reference"}
    return {
        "foxglove.PosesInFrame": {
            "title": "foxglove.PosesInFrame",
            "description": "An array of timestamped poses for an object or reference frame",
            "type": "object",
            "properties": {
                "timestamp": _time("Timestamp of pose"),
                "frame_id": frame,
                "poses": _array(_pose("A pose"), "Poses in 3D space"),
            },
        },
        "foxglove.PoseInFrame": {
            "title": "foxglove.PoseInFrame",
            "description": "A timestamped pose for an object or reference frame in 3D space",
            "type": "object",
            "properties": {
                "timestamp": _time("Timestamp of pose"),
                "frame_id": frame,
                "pose": _pose("Pose in 3D space"),
            },
        },
        "foxglove.FrameTransform": {
            "title": "foxglove.FrameTransform",
            "description": "A transform between two reference frames in 3D space",
            "type": "object",
            "properties": {
                "timestamp": _time("Timestamp of transform"),
                "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
                "child_frame_id": {"type": "string", "description": "Name of the child frame"},
                "translation": _vector3("Translation component of the transform"),
                "rotation": _quaternion("Rotation component of the transform"),
            },
        },
        "foxglove.SceneUpdate": {
            "title": "foxglove.SceneUpdate",
            "description": "An update to the entities displayed in a 3D scene",
            "type": "object",
            "properties": {
                "deletions": _array(
                    {
                        "title": "foxglove.SceneEntityDeletion",
                        "description": "Command to remove previously published entities",
                        "type": "object",
                        "properties": {
                            "timestamp": _time("Only matching entities earlier than this"),
                            "type": _enum(
                                "foxglove.SceneEntityDeletionType",
                                "Type of deletion action to perform",
                                [("MATCHING_ID", 0), ("ALL", 1)],
                            ),
                            "id": {"type": "string", "description": "Identifier to match"},
                        },
                    },
                    "Scene entities to delete",
                ),
                "entities": _array(_scene_entity(), "Scene entities to add or replace"),
            },
        },
        "encircle.Metrics": {
            "title": "encircle.Metrics",
            "description": "Per-step metrics of an encircle episode",
            "type": "object",
            "properties": {
                "timestamp": _time("Timestamp of the step (step * dt)"),
                "step": {"type": "integer", "minimum": 0, "description": "Step t"},
                "hull_margin": {
                    "type": ["number", "null"],
                    "description": "Signed distance from the evader to the hull boundary",
                },
                "nearest_distance": {
                    "type": ["number", "null"],
                    "description": "Distance from the evader to the nearest pursuer",
                },
                "distance_to_capture": {
                    "type": ["number", "null"],
                    "description": "nearest_distance - r_c (capture at <= 0)",
                },
                "encircled": {"type": "boolean", "description": "Definition 1 at step t"},
                "captured": {"type": "boolean", "description": "Definition 2 at step t"},
            },
        },
    }


#: The JSON schemas written into the file, by schema name.
SCHEMAS: dict[str, dict[str, Any]] = _schemas()

#: Topic -> schema name, for every topic :func:`to_mcap` may write.
TOPICS: dict[str, str] = {
    "/pursuers": "foxglove.PosesInFrame",
    "/evader": "foxglove.PoseInFrame",
    "/tf": "foxglove.FrameTransform",
    "/markers/agents": "foxglove.SceneUpdate",
    "/markers/hull": "foxglove.SceneUpdate",
    "/markers/guardians": "foxglove.SceneUpdate",
    "/markers/sectors": "foxglove.SceneUpdate",
    "/markers/capture": "foxglove.SceneUpdate",
    "/metrics": "encircle.Metrics",
}


# -- messages --------------------------------------------------------------------------------
def _f(x: Any) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def _stamp(t: int) -> dict[str, int]:
    ns = round(t * DT * 1e9)
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"sec": int(sec), "nsec": int(nsec)}


def _vec(x: float, y: float) -> dict[str, float]:
    return {"x": float(x), "y": float(y), "z": 0.0}


def _quat_yaw(theta: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2.0), "w": math.cos(theta / 2.0)}


def _pose_msg(x: float, y: float, theta: float = 0.0) -> dict[str, Any]:
    return {"position": _vec(x, y), "orientation": _quat_yaw(theta)}


def _rgba(c: tuple[float, float, float, float]) -> dict[str, float]:
    return {"r": c[0], "g": c[1], "b": c[2], "a": c[3]}


def _line(kind: int, pts: Any, color: tuple[float, float, float, float]) -> dict[str, Any]:
    return {
        "type": kind,
        "pose": _pose_msg(0.0, 0.0),
        "thickness": 2.0,
        "scale_invariant": True,
        "points": [_vec(x, y) for x, y in np.asarray(pts, dtype=float).tolist()],
        "color": _rgba(color),
        "colors": [],
        "indices": [],
    }


def _entity(stamp: dict[str, int], frame: str, eid: str, **prims: Any) -> dict[str, Any]:
    ent: dict[str, Any] = {
        "timestamp": stamp,
        "frame_id": frame,
        "id": eid,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": frame != WORLD_FRAME,
        "metadata": [],
    }
    for key in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        ent[key] = prims.get(key, [])
    return ent


def _update(*entities: dict[str, Any]) -> dict[str, Any]:
    return {"deletions": [], "entities": list(entities)}


def to_mcap(episode: Any, path: str | Path) -> Path:
    """Write ``episode`` to an MCAP file that Foxglove opens; returns the path.

    Parameters
    ----------
    episode : Episode
        The episode to export.
    path : str or Path
        Output file (conventionally ``*.mcap``); missing parent folders are created.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    EncoderUnavailableError
        If the ``mcap`` package is not installed.
    ValidationError
        If ``episode`` is not an Episode; if ``path`` is not a file path, is a directory,
        or its folder cannot be created, checked before anything is written; or if writing
        fails (no permission, a full disk: the partial file is removed). The message names
        the path: ``cannot write the MCAP file to '...': ...``.
    """
    try:
        from mcap.writer import CompressionType, Writer
    except ImportError as exc:
        raise EncoderUnavailableError(_INSTALL) from exc
    import encircle

    scene = scene_of(episode)
    ep = episode
    out = output_path(path, _WHAT, ".mcap")  # before any work: nothing written on error
    side = scene.ray_length
    vmax = max(float(ep.scenario.pursuer_speed), float(ep.scenario.evader_speed))
    arrow_scale = _ARROW_FRACTION * side / vmax
    diameter = _SPHERE_FRACTION * side
    guardian_set = set(scene.guardians)
    topics = [
        t
        for t in TOPICS
        if not (
            (t == "/markers/guardians" and len(scene.guardians) < 3)
            or (t == "/markers/sectors" and not scene.boundary_angles)
        )
    ]
    rays = []
    for a in scene.boundary_angles:
        rays += [(0.0, 0.0), (side * math.cos(a), side * math.sin(a))]
    circle = circle_loop(scene.capture_radius)[:-1]  # LINE_LOOP closes it
    pursuers = np.asarray(ep.pursuers, dtype=float)
    evader = np.asarray(ep.evader, dtype=float)
    u_p = np.asarray(ep.pursuer_inputs, dtype=float)
    u_e = np.asarray(ep.evader_inputs, dtype=float)

    try:
        fh = out.open("wb")
    except OSError as exc:
        raise write_error(out, _WHAT, exc) from exc
    try:
        with fh:
            writer = Writer(fh, compression=CompressionType.ZSTD)
            writer.start(profile="", library=f"encircle {encircle.__version__}")
            schema_ids = {
                name: writer.register_schema(
                    name=name,
                    encoding="jsonschema",
                    data=json.dumps(SCHEMAS[name], sort_keys=True).encode("utf-8"),
                )
                for name in sorted({TOPICS[t] for t in topics})
            }
            channels = {
                t: writer.register_channel(
                    topic=t, message_encoding="json", schema_id=schema_ids[TOPICS[t]]
                )
                for t in topics
            }
            writer.add_metadata(
                "encircle.episode",
                {
                    "scenario": str(ep.scenario.name),
                    "strategy": str(ep.strategy),
                    "evader_policy": str(ep.evader_policy),
                    "seed": str(ep.seed),
                    "steps": str(ep.steps),
                    "captured": str(bool(ep.captured)).lower(),
                    "capture_step": str(ep.capture_step),
                    "capture_radius": repr(scene.capture_radius),
                    "dt_seconds": repr(DT),
                    "roles": json.dumps(scene.roles),
                },
            )
            for t in range(scene.steps + 1):
                stamp = _stamp(t)
                u = u_p[t] if t < scene.steps else None
                w = u_e[t] if t < scene.steps else None
                e = evader[t]
                msgs: dict[str, dict[str, Any]] = {
                    "/pursuers": {
                        "timestamp": stamp,
                        "frame_id": WORLD_FRAME,
                        "poses": [
                            _pose_msg(p[0], p[1], yaw(None if u is None else u[i]))
                            for i, p in enumerate(pursuers[t])
                        ],
                    },
                    "/evader": {
                        "timestamp": stamp,
                        "frame_id": WORLD_FRAME,
                        "pose": _pose_msg(e[0], e[1], yaw(w)),
                    },
                    "/tf": {
                        "timestamp": stamp,
                        "parent_frame_id": WORLD_FRAME,
                        "child_frame_id": EVADER_FRAME,
                        "translation": _vec(e[0], e[1]),
                        "rotation": _quat_yaw(0.0),
                    },
                    "/metrics": {
                        "timestamp": stamp,
                        "step": t,
                        "hull_margin": _f(ep.hull_margin[t]),
                        "nearest_distance": _f(ep.nearest_distance[t]),
                        "distance_to_capture": _f(ep.nearest_distance[t] - scene.capture_radius),
                        "encircled": bool(ep.encircled[t]),
                        "captured": ep.capture_step is not None and t >= ep.capture_step,
                    },
                }
                spheres, texts, arrows = [], [], []
                for i, p in enumerate(pursuers[t]):
                    color = PURSUER_RGBA if (i in guardian_set or not guardian_set) else CHASER_RGBA
                    spheres.append(
                        {
                            "pose": _pose_msg(p[0], p[1]),
                            "size": {"x": diameter, "y": diameter, "z": diameter},
                            "color": _rgba(color),
                        }
                    )
                    texts.append(
                        {
                            "pose": _pose_msg(p[0] + diameter, p[1] + diameter),
                            "billboard": True,
                            "font_size": 14.0,
                            "scale_invariant": True,
                            "color": _rgba((0.1, 0.1, 0.1, 1.0)),
                            "text": f"{i}: {scene.roles[i]}",
                        }
                    )
                spheres.append(
                    {
                        "pose": _pose_msg(e[0], e[1]),
                        "size": {"x": diameter, "y": diameter, "z": diameter},
                        "color": _rgba(EVADER_RGBA),
                    }
                )
                if u is not None and w is not None:
                    moves = [(pursuers[t][i], u[i], PURSUER_RGBA) for i in range(scene.n)]
                    moves.append((e, w, EVADER_RGBA))
                    for pos, vel, color in moves:
                        length = float(np.hypot(vel[0], vel[1])) * arrow_scale
                        if not (length > 0.0 and math.isfinite(length)):
                            continue
                        arrows.append(
                            {
                                "pose": _pose_msg(pos[0], pos[1], yaw(vel)),
                                "shaft_length": 0.75 * length,
                                "shaft_diameter": 0.15 * diameter,
                                "head_length": 0.25 * length,
                                "head_diameter": 0.5 * diameter,
                                "color": _rgba(color),
                            }
                        )
                msgs["/markers/agents"] = _update(
                    _entity(stamp, WORLD_FRAME, "agents", spheres=spheres, texts=texts),
                    _entity(stamp, WORLD_FRAME, "inputs", arrows=arrows),
                )
                msgs["/markers/hull"] = _update(
                    _entity(
                        stamp,
                        WORLD_FRAME,
                        "hull",
                        lines=[_line(1, hull_loop(pursuers[t])[:-1], HULL_RGBA)],
                    )
                )
                msgs["/markers/capture"] = _update(
                    _entity(stamp, EVADER_FRAME, "capture", lines=[_line(1, circle, EVADER_RGBA)])
                )
                if "/markers/guardians" in channels:
                    msgs["/markers/guardians"] = _update(
                        _entity(
                            stamp,
                            WORLD_FRAME,
                            "guardians",
                            lines=[_line(1, pursuers[t][scene.guardians_at(t)], GUARDIANS_RGBA)],
                        )
                    )
                if "/markers/sectors" in channels:
                    colors = [SECTOR_RGBA[m % len(SECTOR_RGBA)] for m in range(len(rays) // 2)]
                    line = _line(2, rays, colors[0])
                    line["colors"] = [_rgba(c) for c in colors for _ in (0, 1)]
                    msgs["/markers/sectors"] = _update(
                        _entity(stamp, EVADER_FRAME, "sectors", lines=[line])
                    )
                ns = stamp["sec"] * 1_000_000_000 + stamp["nsec"]
                for topic in topics:
                    data = json.dumps(msgs[topic], separators=(",", ":"), allow_nan=False)
                    writer.add_message(
                        channel_id=channels[topic],
                        log_time=ns,
                        data=data.encode("utf-8"),
                        publish_time=ns,
                        sequence=t,
                    )
            finish: Any = writer.finish  # the package leaves it unannotated
            finish()
    except OSError as exc:  # a full disk, a vanished folder: no half-written file is left
        out.unlink(missing_ok=True)
        raise write_error(out, _WHAT, exc) from exc
    return out
