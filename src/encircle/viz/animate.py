"""Animations of episodes: GIF (always) and MP4 (where an ffmpeg encoder exists).

:func:`animate_episode` reads an :class:`~encircle.Episode` only (a fresh one or one loaded
with :func:`~encircle.load_episode`) and writes one frame per shown step. Each frame shows
the pursuers (red squares; for egp-tmpc the guardians red and the chasers light red), the
evader (blue circle) with its capture disk (radius ``r_c``, dotted), the paths travelled so
far, the convex hull of all pursuers (brown, dashed), the polygon of the guardians (brown,
solid) and the sector boundary rays drawn from the evader's current position (egp-tmpc:
the partition its guardians are held in at that step, ``info["partitions"]``, the EGP's
when the episode records none; the partition is fixed in the evader-centred frame, so its
rays move with the evader), a time counter and the encirclement/capture status.
:func:`render_frames` yields the same frames as arrays.

Frames
------
The frames show the states ``t = 0, stride, 2*stride, ...`` and always the final state
``t = T``: :func:`frame_times`. Their number is ``ceil(T / stride) + 1``
(:func:`frame_count`); an episode of ``T = 0`` steps gives one frame. The time counter
differs between any two frames, so no encoder merges frames as duplicates.

How frames are drawn (speed)
----------------------------
The figure is built once, on matplotlib's Agg canvas (no pyplot figure, no backend
selected), and every frame only updates the artists' data (``set_data``, ``set_xy``). In
the ``"shared"`` view the static part (axes, grid, ticks, labels, title) is drawn once and
restored from a pixel buffer each frame (*blitting*); the moving artists are drawn on top
in the order a full draw uses (by ``zorder``). The legend, which never changes, and the
status box, which changes rarely, are drawn once into transparent sprites and composited
(an Agg image draw, equal to drawing them to within one level of 255). In the ``"follow"``
view the limits, hence the ticks, change every frame, so the static part is redrawn each
frame (slower). The one difference from drawing every frame from scratch is that the grid
(lines of alpha 0.5) is under the sector rays and trails instead of over them:
``render_frames(..., blit=False)`` draws from scratch, and the tests compare the two.

Frames are streamed to the encoder as they are drawn; no frame is kept, so memory does not
grow with the episode (a GIF holds one previous frame and a 32 MB colour table). A progress
bar (:func:`encircle.progress.progress`) shows on a terminal.

Measured with ``python benchmarks/bench_animate.py`` on the paper episode
(``Scenario.paper("2")``, egp-tmpc vs widest-gap, seed 0; 285 frames then) at 100 dpi, on
the 2 shared cores of the development machine at a load of about 2: before (matplotlib's
``PillowWriter``, a full draw per frame) 477 ms/frame; now 30 to 34 ms/frame for GIF and
33 ms/frame for MP4 in the shared view (drawing alone 28 ms/frame, a full draw 409), and
186 ms/frame (GIF) in the follow view. At a load of about 9 the wall times triple; the CPU
time per frame then was 38 ms (GIF) and 21 ms (MP4, without ffmpeg's own) against 262 and
172 ms before.

Encoders
--------
GIF is written with Pillow (which ships with matplotlib), frame by frame: one global
palette of 256 colours taken from the first and the last frame (which between them show
every artist the animation uses; the frequent colours exactly), every colour mapped to its
nearest palette entry without dithering, and every frame after the first stored as the
rectangle that changed. It loops
forever; each frame lasts ``int(1000 / fps)`` ms. MP4 (H.264, ``yuv420p``) is written by
piping the raw RGBA frames into the ffmpeg executable of ``imageio-ffmpeg``
(``pip install "encircle[anim]"``) when that is importable, else an ``ffmpeg`` on ``PATH``
(:func:`find_ffmpeg`); H.264 needs even sides, so an odd last pixel row or column is
dropped. With no ffmpeg, asking for ``.mp4`` raises
:class:`~encircle.errors.EncoderUnavailableError` saying so, and nothing is written. A
failed encoding removes the partial file.
"""

from __future__ import annotations

import contextlib
import math
import shutil
import subprocess
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon
from matplotlib.text import Text
from numpy.typing import NDArray

from encircle.errors import EncircleError, EncoderUnavailableError, ValidationError
from encircle.geometry import convex_hull
from encircle.progress import progress as progress_bar
from encircle.viz.partitions import held_partitions
from encircle.viz.plots import (
    CHASER_COLOR,
    EVADER_COLOR,
    HULL_COLOR,
    PURSUER_COLOR,
    SECTOR_COLORS,
    displayable,
)

if TYPE_CHECKING:
    from encircle import Episode

__all__ = [
    "ANIMATION_FORMATS",
    "VIEWS",
    "frame_times",
    "frame_count",
    "find_ffmpeg",
    "render_frames",
    "animate_episode",
]

#: File suffixes :func:`animate_episode` writes.
ANIMATION_FORMATS: tuple[str, ...] = (".gif", ".mp4")

#: The views of :func:`animate_episode` and :func:`render_frames`.
VIEWS: tuple[str, ...] = ("shared", "follow")

#: Frame size in inches; at the default 100 dpi a 640 x 640 pixel frame (even sides, as
#: H.264 with yuv420p needs).
FRAME_INCHES = 6.4

#: Axes placement in the figure, fixed: a layout engine would move the axes between frames
#: as the ticks change.
_LAYOUT = {"left": 0.11, "right": 0.97, "bottom": 0.17, "top": 0.94}

#: Status boxes kept as sprites (the status changes with the margin's first decimal; the
#: cache is cleared when full, so memory stays bounded).
_SPRITE_CACHE_SIZE = 64

#: Colours of the GIF palette (the GIF maximum).
_GIF_COLORS = 256

#: Palette entries given to the most frequent colours exactly (see :class:`_GifStream`):
#: half, measured best on the paper episode (mean error 0.027 levels, largest 34; all 256
#: by frequency loses the hue of thin curved lines, none exact shifts white).
_GIF_EXACT = 128

_RGBA = NDArray[np.uint8]


def _positive_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValidationError(f"{name} must be a positive int, got {value!r}")
    return int(value)


#: Highest frame rate of a GIF: its frame delays are whole hundredths of a second, and
#: browsers and common viewers show a delay below 2 (20 ms) as 100 ms, so a faster GIF
#: would play slower than asked (10 fps) or at no defined rate (a 0 delay).
MAX_GIF_FPS = 50

#: Highest frame rate of an MP4 (ffmpeg accepts more; no display shows it).
MAX_MP4_FPS = 240


def check_fps(fps: Any, suffix: str) -> int:
    """``fps`` as an int the format can play: 1 to MAX_GIF_FPS (GIF) or MAX_MP4_FPS (MP4).

    Raises
    ------
    ValidationError
        Naming ``fps``, its value and the format's bound.
    """
    value = _positive_int(fps, "fps")
    gif = suffix.lower() == ".gif"
    most = MAX_GIF_FPS if gif else MAX_MP4_FPS
    if value > most:
        why = (
            "a GIF's frame delays are hundredths of a second and viewers play delays below "
            "20 ms at 100 ms; write an .mp4 for more"
            if gif
            else "no display shows more"
        )
        raise ValidationError(f"fps must be at most {most} for {suffix} ({why}), got {value}")
    return value


def frame_times(steps: int, stride: int = 1) -> NDArray[np.intp]:
    """The steps shown by an animation: ``0, stride, 2*stride, ...`` and ``steps``.

    Parameters
    ----------
    steps : int
        Steps played, ``T`` (>= 0).
    stride : int
        Show every ``stride``-th state (>= 1).

    Returns
    -------
    ndarray of int
        Increasing; ``ceil(steps / stride) + 1`` entries (:func:`frame_count`).
    """
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise ValidationError(f"steps must be an int >= 0, got {steps!r}")
    k = _positive_int(stride, "stride")
    times = np.arange(0, int(steps) + 1, k, dtype=np.intp)
    if times[-1] != steps:
        times = np.append(times, np.intp(steps))
    return times


def frame_count(steps: int, stride: int = 1) -> int:
    """Number of frames of an episode of ``steps`` steps: ``ceil(steps / stride) + 1``."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise ValidationError(f"steps must be an int >= 0, got {steps!r}")
    return -(-int(steps) // _positive_int(stride, "stride")) + 1


def find_ffmpeg() -> str | None:
    """Path of an ffmpeg executable: imageio-ffmpeg's if importable, else one on PATH.

    Returns
    -------
    str or None
        None when no encoder is available.
    """
    try:
        import imageio_ffmpeg
    except ImportError:
        pass
    else:
        try:
            exe = str(imageio_ffmpeg.get_ffmpeg_exe())
        except (RuntimeError, OSError):  # the package is there but without its binary
            exe = ""
        if exe and Path(exe).is_file():
            return exe
    return shutil.which("ffmpeg")


class _Frames:
    """The artists of one animation, updated in place for each shown step."""

    def __init__(self, episode: Episode, figure: Figure, view: str) -> None:
        self.ep = episode
        self.view = view
        self.P = np.asarray(episode.pursuers, dtype=float)
        self.E = np.asarray(episode.evader, dtype=float)
        info = episode.info or {}
        n = self.P.shape[1]
        self.guardians = [int(i) for i in info.get("guardians", [])]
        self.chasers = [int(i) for i in info.get("chasers", [])]
        self.leads = [i for i in range(n) if i not in self.chasers]
        egp = info.get("egp")
        self.rays: NDArray[np.float64] = np.zeros(0)
        #: ``(t, rays)`` of each partition the guardians were held in, from step ``t`` on
        self.ray_log: list[tuple[int, NDArray[np.float64]]] = []
        self.rays_label = "EGP sectors"
        if isinstance(egp, dict) and egp.get("exists") and egp.get("widths"):
            self.rays = _ray_angles(egp["start"], egp["widths"])
            self.ray_log = _partition_rays(info, self.rays.size)
            if self.ray_log:
                self.rays = self.ray_log[0][1]
                self.rays_label = "sectors held"
        pts = np.concatenate([self.P.reshape(-1, 2), self.E])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        self.extent = float(max(hi[0] - lo[0], hi[1] - lo[1], 1.0))
        self.whole = self._square(lo, hi, 0.06)
        self.min_span = 6.0 * float(episode.scenario.capture_radius)

        ax = figure.add_subplot()
        self.ax = ax
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_title(
            displayable(
                f"{episode.scenario.name}: {episode.strategy} vs {episode.evader_policy} "
                f"(seed {episode.seed})"
            ),
            fontsize=10,
        )
        self.ray_lines = [
            ax.plot([], [], color=SECTOR_COLORS[m % len(SECTOR_COLORS)], lw=1.3, zorder=1)[0]
            for m in range(self.rays.size)
        ]
        self.hull = Polygon(
            np.zeros((3, 2)),
            closed=True,
            fill=False,
            edgecolor=HULL_COLOR,
            lw=1.0,
            ls="--",
            zorder=2,
        )
        ax.add_patch(self.hull)
        self.guard_poly = Polygon(
            np.zeros((3, 2)), closed=True, fill=False, edgecolor=HULL_COLOR, lw=1.8, zorder=2
        )
        ax.add_patch(self.guard_poly)
        self.guard_poly.set_visible(bool(self.guardians))
        self.trails = [
            ax.plot([], [], color=PURSUER_COLOR, lw=0.8, alpha=0.4, zorder=1.5)[0] for _ in range(n)
        ]
        (self.e_trail,) = ax.plot([], [], color=EVADER_COLOR, lw=1.0, alpha=0.6, zorder=1.5)
        (self.lead_pts,) = ax.plot(
            [],
            [],
            "s",
            color=PURSUER_COLOR,
            ms=7,
            ls="none",
            zorder=4,
            label="guardian" if self.guardians else "pursuer",
        )
        (self.chaser_pts,) = ax.plot(
            [],
            [],
            "s",
            color=CHASER_COLOR,
            mec=PURSUER_COLOR,
            ms=7,
            ls="none",
            zorder=4,
            label="chaser",
        )
        (self.e_pt,) = ax.plot(
            [], [], "o", color=EVADER_COLOR, ms=8, ls="none", zorder=5, label="evader"
        )
        self.disk = Circle(
            (0.0, 0.0),
            float(episode.scenario.capture_radius),
            fill=False,
            ls=":",
            lw=1.0,
            edgecolor="black",
            zorder=3,
        )
        ax.add_patch(self.disk)
        self.clock = ax.text(
            0.02,
            0.98,
            "",
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=11,
            family="monospace",
            zorder=7,
            bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85, "lw": 0.5},
        )
        self.status = ax.text(
            0.98,
            0.98,
            "",
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=9,
            zorder=7,
            bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85, "lw": 0.5},
        )
        handles: list[Any] = [self.lead_pts, self.e_pt]
        if self.chasers:
            handles.insert(1, self.chaser_pts)
        handles.append(Line2D([], [], color=HULL_COLOR, lw=1.0, ls="--", label="hull (all)"))
        if self.guardians:
            handles.append(Line2D([], [], color=HULL_COLOR, lw=1.8, label="guardians' polygon"))
        if self.rays.size:
            handles.append(Line2D([], [], color=SECTOR_COLORS[0], lw=1.3, label=self.rays_label))
        # below the axes: inside them it hid the agents that pass under it (a follow view
        # moves them everywhere)
        self.legend = ax.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.085),
            ncols=3,
            fontsize=8,
            framealpha=0.85,
        )
        if view == "shared":
            self._set_view(self.whole)

    def moving(self) -> list[Artist]:
        """The artists a blitted frame draws over the static background, in drawing order.

        Everything that changes between frames, and what a full draw puts above it (the
        axes' frame, the legend): in the order of :meth:`matplotlib.axes.Axes.draw` (the
        children sorted by ``zorder``, ties in child order).
        """
        moving: list[Artist] = [
            *self.ray_lines,
            self.hull,
            self.guard_poly,
            *self.trails,
            self.e_trail,
            self.lead_pts,
            self.chaser_pts,
            self.e_pt,
            self.disk,
            self.clock,
            self.status,
            self.legend,
            *self.ax.spines.values(),
        ]
        chosen = {id(a) for a in moving}
        ordered = [a for a in self.ax.get_children() if id(a) in chosen]
        ordered.sort(key=lambda a: a.get_zorder())
        return ordered

    @staticmethod
    def _square(
        lo: NDArray[np.float64], hi: NDArray[np.float64], pad: float, min_span: float = 1.0
    ) -> tuple[float, float, float, float]:
        span = float(max(hi[0] - lo[0], hi[1] - lo[1], min_span))
        mid = 0.5 * (lo + hi)
        half = 0.5 * span * (1.0 + 2.0 * pad)
        return (mid[0] - half, mid[0] + half, mid[1] - half, mid[1] + half)

    def _set_view(self, lim: tuple[float, float, float, float]) -> None:
        self.ax.set_xlim(lim[0], lim[1])
        self.ax.set_ylim(lim[2], lim[3])

    def update(self, t: int) -> None:
        """Set every artist to the state at step ``t`` (and the view, when following)."""
        P, E, ep = self.P, self.E, self.ep
        e = E[t]
        if self.view == "follow":
            pts = np.concatenate([P[t], E[t : t + 1]])
            self._set_view(
                self._square(pts.min(axis=0), pts.max(axis=0), 0.15, min_span=self.min_span)
            )
        reach = 4.0 * self.extent
        rays = self.rays
        for t_from, held in self.ray_log:  # the partition in force at step t
            if t_from <= t:
                rays = held
        for line, phi in zip(self.ray_lines, rays, strict=True):
            line.set_data(
                [e[0], e[0] + reach * math.cos(phi)], [e[1], e[1] + reach * math.sin(phi)]
            )
        self.hull.set_xy(_polygon_xy(P[t]))
        if self.guardians:
            self.guard_poly.set_xy(_polygon_xy(P[t, self.guardians]))
        for i, line in enumerate(self.trails):
            line.set_data(P[: t + 1, i, 0], P[: t + 1, i, 1])
        self.e_trail.set_data(E[: t + 1, 0], E[: t + 1, 1])
        self.lead_pts.set_data(P[t, self.leads, 0], P[t, self.leads, 1])
        self.chaser_pts.set_data(P[t, self.chasers, 0], P[t, self.chasers, 1])
        self.e_pt.set_data([e[0]], [e[1]])
        self.disk.center = (float(e[0]), float(e[1]))
        width = len(str(ep.steps))
        self.clock.set_text(f"t = {t:>{width}d} / {ep.steps}")
        margin = float(ep.hull_margin[t])
        text = (
            f"encircled (margin {margin:.1f})"
            if bool(ep.encircled[t])
            else f"OUTSIDE the hull ({margin:.1f})"
        )
        if ep.captured and ep.capture_step is not None and t >= int(ep.capture_step):
            text += "\ncaptured"
        self.status.set_text(text)
        self.status.set_color("black" if bool(ep.encircled[t]) else PURSUER_COLOR)


def _polygon_xy(points: NDArray[np.float64]) -> NDArray[np.float64]:
    hull = convex_hull(points)
    if hull.shape[0] == 1:
        return np.vstack([hull, hull])
    return hull


class _Sprite:
    """An artist drawn once on a transparent layer, composited where it was drawn."""

    def __init__(self, canvas: Any, artist: Artist) -> None:
        renderer = canvas.get_renderer()
        keep = canvas.copy_from_bbox(canvas.figure.bbox)
        renderer.clear()  # transparent
        artist.draw(renderer)
        layer = np.asarray(canvas.buffer_rgba())
        rows = np.flatnonzero(layer[..., 3].any(axis=1))
        cols = np.flatnonzero(layer[..., 3].any(axis=0))
        self.image: _RGBA | None = None
        self.x = self.y = 0
        if rows.size:
            r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
            # Agg's draw_image takes the rows bottom-up, from (x, y) = bottom-left corner
            self.image = np.ascontiguousarray(layer[r0:r1, c0:c1][::-1])
            self.x, self.y = c0, layer.shape[0] - r1
        canvas.restore_region(keep)

    def draw(self, canvas: Any) -> None:
        if self.image is not None:
            renderer = canvas.get_renderer()
            gc = renderer.new_gc()
            renderer.draw_image(gc, self.x, self.y, self.image)
            gc.restore()


class _FramePainter:
    """Draws the frames of one episode on one Agg canvas (see the module docstring)."""

    def __init__(self, episode: Episode, view: str, dpi: int, *, blit: bool) -> None:
        figure = Figure(figsize=(FRAME_INCHES, FRAME_INCHES), dpi=dpi)
        self.canvas: Any = FigureCanvasAgg(figure)  # matplotlib's Agg methods are untyped
        figure.subplots_adjust(**_LAYOUT)
        self.frames = _Frames(episode, figure, view)
        self.blit = blit
        self.static_view = view == "shared"
        self.order = self.frames.moving()
        self.background: Any = None
        self.legend: _Sprite | None = None
        self.status: dict[tuple[str, str], _Sprite] = {}  # by (text, colour)
        if blit:
            for artist in self.order:
                artist.set_animated(True)  # a canvas draw leaves them out

    def _background(self) -> None:
        if self.background is None or not self.static_view:
            self.canvas.draw()  # the static artists only
            if self.static_view:
                self.background = self.canvas.copy_from_bbox(self.canvas.figure.bbox)
        else:
            self.canvas.restore_region(self.background)

    def _status_sprite(self, status: Text) -> _Sprite:
        key = (status.get_text(), str(status.get_color()))
        sprite = self.status.get(key)
        if sprite is None:
            if len(self.status) >= _SPRITE_CACHE_SIZE:
                self.status.clear()
            sprite = self.status[key] = _Sprite(self.canvas, status)
        return sprite

    def frame(self, t: int) -> _RGBA:
        """The RGBA frame of step ``t``: a view of the canvas, valid until the next call."""
        frames = self.frames
        frames.update(t)
        if not self.blit:
            self.canvas.draw()
            return np.asarray(self.canvas.buffer_rgba())
        self._background()
        renderer = self.canvas.get_renderer()
        for artist in self.order:
            if artist is frames.legend:
                if self.legend is None:
                    self.legend = _Sprite(self.canvas, artist)
                self.legend.draw(self.canvas)
            elif artist is frames.status:
                self._status_sprite(frames.status).draw(self.canvas)
            else:
                artist.draw(renderer)
        return np.asarray(self.canvas.buffer_rgba())


def _check_view(view: Any) -> str:
    if view not in VIEWS:
        raise ValidationError(f"view must be one of {list(VIEWS)}, got {view!r}")
    return str(view)


def _check_episode(episode: Any) -> None:
    import encircle

    if not isinstance(episode, encircle.Episode):
        raise ValidationError(f"episode must be an Episode, got {episode!r}")


def _ray_angles(start: Any, widths: Any) -> NDArray[np.float64]:
    """The boundary ray angles of a partition ``(start, widths)``."""
    w = np.asarray(widths, dtype=float)
    out: NDArray[np.float64] = float(start) + np.concatenate([[0.0], np.cumsum(w[:-1])])
    return out


def _partition_rays(info: dict[str, Any], M: int) -> list[tuple[int, NDArray[np.float64]]]:
    """The partitions egp-tmpc held its guardians in, ``(first step, rays)``, in order.

    From :func:`encircle.viz.partitions.held_partitions`; ``[]``: the EGP's rays are drawn.
    """
    return [(t, _ray_angles(start, w)) for t, start, w in held_partitions(info, M)]


def render_frames(
    episode: Episode,
    stride: int = 1,
    *,
    dpi: int = 100,
    view: str = "shared",
    blit: bool = True,
) -> Iterator[NDArray[np.uint8]]:
    """The frames of :func:`animate_episode`, as RGB arrays, one per shown step.

    Parameters
    ----------
    episode : Episode
        A simulated or loaded episode.
    stride : int
        Show every ``stride``-th step (>= 1); the final state is always shown
        (:func:`frame_times`).
    dpi : int
        Resolution; a frame is ``int(6.4 * dpi)`` pixels square.
    view : {"shared", "follow"}
        As in :func:`animate_episode`.
    blit : bool
        True (default): redraw only what changes (see the module docstring). False: draw
        every frame from scratch (slow; the reference the fast frames are checked against).

    Yields
    ------
    ndarray of uint8, shape (H, W, 3)
        A new array per frame.

    Raises
    ------
    ValidationError
        Not an episode, or a bad ``stride``/``dpi``/``view``.
    """
    _check_episode(episode)
    times = frame_times(episode.steps, stride)
    painter = _FramePainter(episode, _check_view(view), _positive_int(dpi, "dpi"), blit=blit)
    for t in times:
        yield np.array(painter.frame(int(t))[..., :3])


def _colour_keys(rgba: _RGBA) -> NDArray[np.intp]:
    """Each pixel's colour as one integer ``R + 256 G + 65536 B`` (alpha dropped)."""
    packed = np.ascontiguousarray(rgba).view("<u4")[..., 0]
    keys: NDArray[np.intp] = (packed & 0xFFFFFF).astype(np.intp)
    return keys


def _unpack(keys: NDArray[np.intp]) -> NDArray[np.intp]:
    """The ``(K, 3)`` RGB colours of colour keys (:func:`_colour_keys`)."""
    rgb: NDArray[np.intp] = np.stack([keys & 255, (keys >> 8) & 255, keys >> 16], axis=1)
    return rgb


class _GifStream:
    """A GIF written frame by frame (Pillow's encoder, one global palette).

    The palette: the :data:`_GIF_EXACT` most frequent colours of the palette frames,
    exactly (background, grid, text, markers), and the rest of the 256 entries chosen by
    Pillow's maximum-coverage quantizer among their other colours, each counted once (the
    antialiasing shades of thin lines, too rare to be among the most frequent, keep their
    hue). Every colour goes to its nearest palette entry (Euclidean RGB), looked up in a
    table filled as new colours appear; Pillow's own mapping onto a given palette is
    approximate (it turns white into (252, 252, 252)).
    """

    def __init__(self, file: IO[bytes], fps: int, palette_frames: Sequence[_RGBA]) -> None:
        from PIL import Image

        self.file = file
        self.duration = int(1000 / fps)
        keys = np.concatenate([_colour_keys(f).ravel() for f in palette_frames])
        colours, counts = np.unique(keys, return_counts=True)
        by_count = colours[np.argsort(-counts, kind="stable")]
        palette = _unpack(by_count[:_GIF_EXACT])
        rest = by_count[_GIF_EXACT:]
        if rest.size:
            spare = min(_GIF_COLORS - _GIF_EXACT, rest.size)
            strip = Image.fromarray(_unpack(rest).astype(np.uint8)[None, :, :])
            chosen = strip.quantize(spare, method=Image.Quantize.MAXCOVERAGE).getpalette() or []
            extra = np.asarray(chosen[: 3 * spare], dtype=np.intp).reshape(-1, 3)
            palette = np.concatenate([palette, extra])
        self.palette = palette
        padded = np.zeros((_GIF_COLORS, 3), dtype=np.uint8)
        padded[: len(palette)] = palette
        self.palette_bytes = padded.tobytes()
        self.lut = np.full(1 << 24, -1, dtype=np.int16)  # colour key -> palette index
        self._learn(colours)
        self.previous: NDArray[np.uint8] | None = None

    def _learn(self, keys: NDArray[np.intp]) -> None:
        """Give each colour of ``keys`` (unique) its nearest palette entry."""
        pal = self.palette.astype(np.int32)
        for chunk in np.array_split(keys, max(1, len(keys) // 2048)):
            rgb = _unpack(chunk).astype(np.int32)
            dist = ((rgb[:, None, :] - pal[None, :, :]) ** 2).sum(axis=2)
            self.lut[chunk] = np.argmin(dist, axis=1)

    def _indices(self, rgba: _RGBA) -> NDArray[np.uint8]:
        keys = _colour_keys(rgba)
        index = self.lut[keys]
        unseen = index < 0
        if unseen.any():
            self._learn(np.unique(keys[unseen]))
            index = self.lut[keys]
        out: NDArray[np.uint8] = index.astype(np.uint8)
        return out

    def _image(self, index: NDArray[np.uint8]) -> Any:
        from PIL import Image

        image = Image.fromarray(np.ascontiguousarray(index))  # mode "L" ...
        image.putpalette(self.palette_bytes)  # ... now "P"
        return image

    def write(self, rgba: _RGBA) -> None:
        from PIL import GifImagePlugin

        index = self._indices(rgba)
        if self.previous is None:
            image = self._image(index)
            header, _ = GifImagePlugin.getheader(image, info={"loop": 0})
            chunks = [*header, *GifImagePlugin.getdata(image, duration=self.duration)]
        else:
            changed = index != self.previous
            rows = np.flatnonzero(changed.any(axis=1))
            cols = np.flatnonzero(changed.any(axis=0))
            if rows.size:
                r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
            else:  # an unchanged frame still lasts its time: store one pixel again
                r0, r1, c0, c1 = 0, 1, 0, 1
            part = self._image(index[r0:r1, c0:c1])
            chunks = GifImagePlugin.getdata(part, offset=(c0, r0), duration=self.duration)
        for chunk in chunks:
            self.file.write(chunk)
        self.previous = index

    def close(self) -> None:
        self.file.write(b";")  # the GIF trailer


class _FfmpegPipe:
    """An MP4 (H.264) written by an ffmpeg process reading raw RGBA frames on its stdin."""

    def __init__(self, exe: str, path: Path, fps: int, size: tuple[int, int]) -> None:
        self.size = size
        self.path = path
        self.log = tempfile.TemporaryFile()  # noqa: SIM115 (closed by close/abort)
        args = [
            exe,
            "-f",
            "rawvideo",
            "-vcodec",
            "rawvideo",
            "-s",
            f"{size[0]}x{size[1]}",
            "-pix_fmt",
            "rgba",
            "-framerate",
            str(fps),
            "-loglevel",
            "error",
            "-i",
            "pipe:",
            "-vcodec",
            "h264",
            "-pix_fmt",
            "yuv420p",
            "-metadata",
            f"title={path.stem}",
            "-y",
            str(path),
        ]
        self.process = subprocess.Popen(
            args, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self.log
        )
        stdin = self.process.stdin
        if stdin is None:  # pragma: no cover - Popen with stdin=PIPE always gives one
            raise EncoderUnavailableError(f"path {str(path)!r}: cannot open a pipe to ffmpeg")
        self.stdin: IO[bytes] = stdin

    def _failure(self) -> EncircleError:
        self.log.seek(0)
        message = self.log.read().decode(errors="replace").strip().splitlines()
        detail = message[-1] if message else f"exit status {self.process.returncode}"
        return EncoderUnavailableError(f"path {str(self.path)!r}: ffmpeg failed: {detail}")

    def write(self, rgba: _RGBA) -> None:
        w, h = self.size
        frame = rgba if rgba.shape[:2] == (h, w) else np.ascontiguousarray(rgba[:h, :w])
        try:
            self.stdin.write(frame.data)
        except (BrokenPipeError, OSError):
            self.process.wait()
            raise self._failure() from None

    def close(self) -> None:
        with contextlib.suppress(BrokenPipeError, OSError):
            self.stdin.close()
        code = self.process.wait()
        try:
            if code != 0:
                raise self._failure()
        finally:
            self.log.close()

    def abort(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()
        with contextlib.suppress(BrokenPipeError, OSError):
            self.stdin.close()
        self.log.close()


def animate_episode(
    episode: Episode,
    path: str | Path,
    fps: int = 10,
    stride: int = 1,
    *,
    dpi: int = 100,
    view: str = "shared",
    progress: bool | None = None,
) -> Path:
    """Write an animation of ``episode`` to ``path`` (``.gif`` or ``.mp4``).

    Parameters
    ----------
    episode : Episode
        A simulated or loaded episode.
    path : str or Path
        Output file; its suffix picks the format (``.gif``: Pillow; ``.mp4``: ffmpeg,
        H.264). Missing parent directories are created.
    fps : int
        Frames per second: 1 to :data:`MAX_GIF_FPS` (50) for a GIF, to
        :data:`MAX_MP4_FPS` (240) for an MP4.
    stride : int
        Show every ``stride``-th step (>= 1); the final state is always shown. The
        animation has :func:`frame_count` ``(episode.steps, stride)`` frames.
    dpi : int
        Resolution; a frame is ``int(6.4 * dpi)`` pixels square (an odd side loses its
        last pixel in MP4).
    view : {"shared", "follow"}
        ``"shared"``: one fixed view of the whole episode; ``"follow"``: every frame
        frames the current state (at least ``6 r_c`` wide), zooming in as the pursuers
        close in (every frame redraws its ticks: several times slower).
    progress : bool or None
        Progress bar on standard error (:func:`encircle.progress.progress`): None
        (default) shows it only on a terminal, False never, True always.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValidationError
        An unknown suffix, or a bad ``fps``/``stride``/``dpi``/``view``.
    EncoderUnavailableError
        ``.mp4`` without an ffmpeg encoder (the message says how to get one), or ffmpeg
        failing (its last message line is quoted).
    OSError
        The file cannot be written.
    """
    _check_episode(episode)
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        raise ValidationError(
            f"path {str(out)!r}: unknown animation format {out.suffix!r}; "
            f"use one of {list(ANIMATION_FORMATS)}"
        )
    fps_ = check_fps(fps, suffix)
    dpi_ = _positive_int(dpi, "dpi")
    times = frame_times(episode.steps, stride)
    view_ = _check_view(view)
    exe: str | None = None
    if suffix == ".mp4":
        exe = find_ffmpeg()
        if exe is None:
            raise EncoderUnavailableError(
                f"path {str(out)!r}: cannot write MP4, no ffmpeg encoder found (install "
                f"the 'anim' extra, pip install \"encircle[anim]\", for imageio-ffmpeg, or "
                f"put ffmpeg on PATH); a .gif needs no encoder"
            )

    painter = _FramePainter(episode, view_, dpi_, blit=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    bar = progress_bar(times, desc=f"animate {out.name}", enabled=progress)
    started = done = False
    try:
        if exe is not None:
            w, h = painter.canvas.get_width_height(physical=True)
            started = True
            pipe = _FfmpegPipe(exe, out, fps_, (w - w % 2, h - h % 2))
            try:
                for t in bar:
                    pipe.write(painter.frame(int(t)))
            except BaseException:
                pipe.abort()
                raise
            pipe.close()
        else:
            last = np.array(painter.frame(int(times[-1])))
            first = painter.frame(int(times[0]))
            started = True
            with out.open("wb") as file:
                gif = _GifStream(file, fps_, [first, last])
                for t in bar:
                    gif.write(painter.frame(int(t)))
                gif.close()
        done = True
    finally:
        bar.close()
        if started and not done:
            out.unlink(missing_ok=True)
    return out
