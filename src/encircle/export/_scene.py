"""What the exporters draw, computed once from an episode's recorded data.

Shared by :mod:`encircle.export.mcap` and :mod:`encircle.export.rerun` so that both
formats show the same things: the convex hull of the pursuers (Definition 1, via
:func:`encircle.geometry.convex_hull`), the guardians' polygon, the EGP's boundary rays
(Definition 3, evader-centred frame) and the capture circle (Definition 2). Nothing here
reaches back into a controller.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from encircle.errors import ValidationError
from encircle.geometry import convex_hull

if TYPE_CHECKING:
    from encircle import Episode

__all__ = [
    "DT",
    "CIRCLE_SIDES",
    "Scene",
    "scene_of",
    "hull_loop",
    "circle_loop",
    "yaw",
    "output_path",
    "write_error",
]

#: Time between two steps, in seconds: the paper's dynamics, eq. (1), are in steps, and
#: the exported logs put step ``t`` at ``t * DT`` seconds.
DT = 1.0

#: The capture circle is drawn as a regular polygon with this many sides (its vertices lie
#: on the circle; 64 sides keep the chord within 0.12 % of ``r_c``).
CIRCLE_SIDES = 64

#: RGBA colours, after the paper's figures (as :mod:`encircle.viz.plots`).
PURSUER_RGBA = (0.839, 0.153, 0.157, 1.0)
CHASER_RGBA = (1.0, 0.596, 0.588, 1.0)
EVADER_RGBA = (0.122, 0.467, 0.706, 1.0)
HULL_RGBA = (0.549, 0.290, 0.102, 1.0)
GUARDIANS_RGBA = (0.169, 0.431, 0.169, 1.0)
SECTOR_RGBA = (
    (0.173, 0.627, 0.173, 1.0),
    (1.0, 0.498, 0.055, 1.0),
    (0.580, 0.404, 0.741, 1.0),
    (0.090, 0.745, 0.812, 1.0),
    (0.890, 0.467, 0.761, 1.0),
    (0.737, 0.741, 0.133, 1.0),
    (0.498, 0.498, 0.498, 1.0),
    (0.0, 0.427, 0.357, 1.0),
)


@dataclass(frozen=True)
class Scene:
    """The episode's static facts, in the form the exporters need.

    Attributes
    ----------
    steps : int
        ``T``; states ``0 .. T`` are exported.
    n : int
        Number of pursuers.
    guardians : list of int
        Guardian pursuers in sector order (empty for strategies without roles).
    boundary_angles : list of float
        The EGP's boundary rays ``phi_m`` (empty without an EGP), radians, evader frame.
    ray_length : float
        Length of a drawn ray: the side of the box holding every recorded position.
    capture_radius : float
        ``r_c``.
    roles : list of str
        Per pursuer: ``"guardian of sector m"``, ``"chaser"`` or ``"pursuer"`` (the roles of
        ``t = 0``).
    frames : list of list of int
        The guardians in sector order at each frame (:func:`encircle.metrics.
        guardians_by_frame`; empty for strategies without roles): :meth:`guardians_at`.
    """

    steps: int
    n: int
    guardians: list[int]
    boundary_angles: list[float]
    ray_length: float
    capture_radius: float
    roles: list[str]
    frames: list[list[int]] = field(default_factory=list)

    def guardians_at(self, t: int) -> list[int]:
        """The guardians in sector order at frame ``t`` (handovers included)."""
        return self.frames[t] if self.frames else list(self.guardians)


def _check(episode: Any) -> Episode:
    import encircle  # the public API: the module holding Episode may move

    if not isinstance(episode, encircle.Episode):
        raise ValidationError(f"episode must be an Episode, got {type(episode).__name__}")
    return episode


def scene_of(episode: Any) -> Scene:
    """Validate ``episode`` and collect what the exporters draw besides the positions."""
    ep = _check(episode)
    info: Mapping[str, Any] = ep.info if isinstance(ep.info, Mapping) else {}
    n = int(ep.pursuers.shape[1])
    egp = info.get("egp")
    angles: list[float] = []
    sector_of: dict[int, int] = {}
    if isinstance(egp, Mapping) and egp.get("exists", True) and egp.get("start") is not None:
        start = float(egp["start"])
        widths = [float(w) for w in egp.get("widths", [])]
        if math.isfinite(start) and widths and all(math.isfinite(w) for w in widths):
            angles = [start + sum(widths[:m]) for m in range(len(widths))]
            sector_of = {int(i): m for m, i in enumerate(egp.get("pursuers", []))}
    guardians = [int(i) for i in info.get("guardians", []) or []]
    if not sector_of:
        sector_of = {i: m for m, i in enumerate(guardians)}
    roles = []
    for i in range(n):
        if i in sector_of:
            roles.append(f"guardian of sector {sector_of[i]}")
        else:
            roles.append("chaser" if guardians else "pursuer")
    pts = np.vstack([np.asarray(ep.pursuers).reshape(-1, 2), ep.evader])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    side = float(max(pts.max(axis=0) - pts.min(axis=0))) if pts.size else 1.0
    frames: list[list[int]] = []
    if guardians:
        from encircle.metrics import guardians_by_frame

        by_frame = guardians_by_frame(ep)
        assert by_frame is not None
        frames = by_frame.tolist()
    return Scene(
        steps=ep.steps,
        n=n,
        guardians=guardians,
        boundary_angles=angles,
        ray_length=max(side, 1.0),
        capture_radius=float(ep.scenario.capture_radius),
        roles=roles,
        frames=frames,
    )


def hull_loop(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Convex hull vertices of ``points`` (counter-clockwise), closed: first repeated last."""
    v = convex_hull(points)
    return np.vstack([v, v[:1]])


def circle_loop(radius: float, sides: int = CIRCLE_SIDES) -> NDArray[np.float64]:
    """A closed regular polygon inscribed in the circle of ``radius`` around the origin."""
    a = np.linspace(0.0, 2.0 * math.pi, sides + 1)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a)])


def yaw(u: NDArray[np.float64] | None) -> float:
    """Heading of an input (radians), 0 for no input or a zero input."""
    if u is None or not np.all(np.isfinite(u)) or not np.any(u):
        return 0.0
    return math.atan2(float(u[1]), float(u[0]))


def output_path(path: Any, what: str, suffix: str) -> Path:
    """``path`` checked as an exporter's output file, its missing parent folders created.

    Called before anything is drawn or written, as :meth:`encircle.Episode.save` and
    :meth:`encircle.Episode.to_html` check their paths (the same wording).

    Parameters
    ----------
    path : str or Path
        The output file.
    what : str
        What is written, for the message (``"the MCAP file"``).
    suffix : str
        The conventional suffix (``".mcap"``), for the message's hint.

    Returns
    -------
    Path
        ``Path(path)``.

    Raises
    ------
    ValidationError
        ``path`` is not a non-empty str or Path, is a directory, or its folder cannot be
        created (a file in the way, a read-only or missing place): "cannot write {what}
        to '{path}': ...".
    """
    from encircle.episode import _file_path

    p = _file_path(
        path,
        f"a file path (conventionally ending in {suffix})",
        f"write {what} to",
        f"give a file name, conventionally ending in {suffix}",
    )
    # the nearest existing ancestor must be a folder (a file there: say so, not EEXIST)
    folder = next((a for a in p.parents if a.exists()), None)
    if folder is not None and not folder.is_dir():
        raise ValidationError(
            f"cannot write {what} to {str(p)!r}: Not a directory ({str(folder)!r} is not a folder)"
        )
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(p, what, exc) from exc
    return p


def write_error(path: Path, what: str, exc: BaseException) -> ValidationError:
    """The :class:`ValidationError` for an error raised while writing ``what`` to ``path``.

    An :class:`OSError` gives its ``strerror`` (``"Permission denied"``); anything else
    its text.
    """
    if isinstance(exc, OSError) and exc.strerror:
        why = exc.strerror
        if exc.filename is not None and str(exc.filename) != str(path):
            why += f" ({str(exc.filename)!r})"
    else:  # rerun-sdk: "Failed to create file: Is a directory (os error 21), path: ..."
        why = str(exc) or type(exc).__name__
        why = re.sub(r", path: .*$", "", why.removeprefix("Failed to create file: "))
    return ValidationError(f"cannot write {what} to {str(path)!r}: {why}")
