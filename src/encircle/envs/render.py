"""Rendering of the environments: ``"rgb_array"`` frames and a ``"human"`` window.

Both modes draw the same picture, in the colours of :mod:`encircle.viz.plots` (the paper's
figures): pursuers red, the evader blue with its capture circle, the pursuers' convex hull
brown, and the recent trail of every agent. The view is square and fixed at reset to the
initial positions (padded); it only grows, never shrinks, when an agent leaves it.

* ``"rgb_array"`` draws into a matplotlib :class:`~matplotlib.figure.Figure` on the
  non-interactive Agg canvas (no pyplot, no global state, works headless) and returns a
  ``uint8`` array of shape ``(H, W, 3)``. The static part (axes, grid, ticks) is drawn
  again only when the view grows; otherwise it is restored from a pixel buffer and only
  the moving artists are drawn over it (blitting, as :mod:`encircle.viz.animate` does; the
  grid then lies under the hull's faint fill instead of over it).
* ``"human"`` draws into a :mod:`matplotlib.pyplot` window and pauses ``1 / fps`` seconds
  per frame; ``render()`` returns None. It needs a display and an interactive matplotlib
  backend.

``metadata["render_modes"]`` is always :data:`RENDER_MODES` (both modes), whatever the
machine: the modes are the environment's, not the display's. (Gymnasium's ``make`` wraps an
environment that does not list ``"human"`` in its pygame ``HumanRendering`` wrapper, which
fails headless.)

Without a display (headless): fall back, with a warning
    Whether a window can open is decided **at construction**, by :func:`opens_window`:
    no window when :func:`human_render_available` is false (no ``DISPLAY`` or
    ``WAYLAND_DISPLAY`` on Linux and the BSDs, or ``MPLBACKEND`` naming a non-interactive
    backend) or when matplotlib's backend resolves to a non-interactive one. Then the
    environment is built all the same, with one :class:`HeadlessRenderWarning` (a
    ``UserWarning``) saying so, and ``render()`` draws nothing and returns None, as
    ``"human"`` does (no window, no pause, matplotlib not imported). Training scripts and
    conformance tests (PettingZoo's ``render_test``, which always builds a ``"human"``
    environment first) so run unchanged on a headless machine. To make it an error
    instead: ``warnings.simplefilter("error", HeadlessRenderWarning)`` (raised at
    construction).

Matplotlib is imported only when a renderer is built.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections import deque
from typing import Any

import numpy as np
from numpy.typing import NDArray

from encircle.errors import ValidationError
from encircle.geometry import convex_hull

__all__ = [
    "FRAME_SIZE",
    "RENDER_FPS",
    "RENDER_MODES",
    "HeadlessRenderWarning",
    "Renderer",
    "check_render_mode",
    "human_render_available",
    "opens_window",
]

#: Frames per second of ``"human"`` rendering (also ``metadata["render_fps"]``).
RENDER_FPS = 10

#: Width and height of an ``"rgb_array"`` frame, in pixels.
FRAME_SIZE = 480

#: Steps of trail drawn behind each agent.
TRAIL = 100

_NON_INTERACTIVE = ("agg", "cairo", "pdf", "pgf", "ps", "svg", "template")
_DPI = 100


def human_render_available() -> bool:
    """Whether ``"human"`` rendering can open a window here.

    False when ``MPLBACKEND`` names a non-interactive backend (``agg``, ``pdf``, ...,
    or a ``module://`` backend such as Jupyter's inline one), and on X11/Wayland systems
    (Linux and the BSDs) when neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` is set. Elsewhere
    (macOS, Windows) a display is assumed. Matplotlib is not imported.
    """
    backend = os.environ.get("MPLBACKEND", "").strip().lower()
    if backend in _NON_INTERACTIVE or backend.startswith("module://"):
        return False
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


#: The render modes of the environments (their ``metadata["render_modes"]``), on every
#: machine; ``"human"`` without a display falls back (see the module docstring).
RENDER_MODES: tuple[str, ...] = ("human", "rgb_array")


class HeadlessRenderWarning(UserWarning):
    """``render_mode="human"`` where no window can open: nothing will be shown."""


def check_render_mode(render_mode: str | None) -> str | None:
    """Validate ``render_mode``: None or one of :data:`RENDER_MODES`.

    Raises
    ------
    ValidationError
        Any other value.
    """
    if render_mode is None or render_mode in RENDER_MODES:
        return render_mode
    raise ValidationError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")


def _backend_is_interactive(backend: str) -> bool:
    backend = backend.strip().lower()
    return not (backend in _NON_INTERACTIVE or backend.startswith("module://"))


def opens_window(render_mode: str | None) -> bool:
    """Whether an environment built with ``render_mode`` shows a window (decided once).

    True only for ``"human"`` where :func:`human_render_available` holds and matplotlib's
    backend (resolved here, which imports :mod:`matplotlib.pyplot`) is interactive. For
    ``"human"`` without either, warns :class:`HeadlessRenderWarning` (one line, naming
    ``render_mode`` and the reason) and returns False; the caller falls back to drawing
    nothing.
    """
    if render_mode != "human":
        return False
    chosen = os.environ.get("MPLBACKEND", "").strip()
    if chosen and not _backend_is_interactive(chosen):
        reason = f"MPLBACKEND={chosen!r} is not an interactive backend"
    elif not human_render_available():
        reason = (
            f"no display (DISPLAY={os.environ.get('DISPLAY')!r}, "
            f"WAYLAND_DISPLAY={os.environ.get('WAYLAND_DISPLAY')!r})"
        )
    else:
        import matplotlib

        backend = str(matplotlib.get_backend())
        if not _backend_is_interactive(backend):
            reason = f"matplotlib's backend {backend!r} is not interactive"
        else:
            failed = _load_backend(backend)
            if failed is None:
                return True
            reason = failed
    warnings.warn(
        f"render_mode 'human': {reason}; no window will open and render() returns None "
        "(use render_mode 'rgb_array' for frames)",
        HeadlessRenderWarning,
        stacklevel=3,
    )
    return False


def _load_backend(name: str) -> str | None:
    """Load matplotlib's backend ``name`` now; None if it loaded and is interactive.

    ``matplotlib.get_backend()`` names the backend asked for (``MPLBACKEND``, the
    rcParams), which may not load (its toolkit missing: ``TkAgg`` without tkinter); pyplot
    would then fall back to a non-interactive one later, at the first figure. Loading it
    here decides the fallback at construction. Returns the reason otherwise.
    """
    import matplotlib
    import matplotlib.pyplot as plt

    try:
        plt.switch_backend(name)
    except (ImportError, RuntimeError, ValueError) as exc:
        return f"matplotlib's backend {name!r} cannot be loaded ({exc})"
    now = str(matplotlib.get_backend())
    if not _backend_is_interactive(now):
        return f"matplotlib's backend {name!r} fell back to {now!r}"
    return None


class Renderer:
    """Draws the game; one per environment, built on the first ``render()``.

    Parameters
    ----------
    mode : {"rgb_array", "human"}
        See the module docstring.
    n_pursuers : int
        Number of pursuers drawn.
    size : int
        Frame width and height in pixels (``"rgb_array"``).
    window : bool
        ``"human"`` only: False builds the headless fallback, which draws nothing
        (:func:`opens_window` decides).
    """

    def __init__(
        self, mode: str, n_pursuers: int, size: int = FRAME_SIZE, *, window: bool = True
    ) -> None:
        self.mode = mode
        self._pyplot: Any = None
        self._headless = mode == "human" and not window
        if self._headless:
            return
        from matplotlib.colors import to_rgb
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle, Polygon

        from encircle.viz.plots import EVADER_COLOR, HULL_COLOR, PURSUER_COLOR

        if mode == "human":
            import matplotlib
            import matplotlib.pyplot as plt

            backend = str(matplotlib.get_backend()).lower()
            if not _backend_is_interactive(backend):
                raise ValidationError(
                    f"render_mode 'human' needs an interactive matplotlib backend, got "
                    f"{backend!r}; use render_mode 'rgb_array'"
                )
            self._pyplot = plt
            self.figure = plt.figure(figsize=(6.0, 6.0))
            self.canvas = self.figure.canvas
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self.figure = Figure(figsize=(size / _DPI, size / _DPI), dpi=_DPI)
            self.canvas = FigureCanvasAgg(self.figure)
        ax = self.figure.add_axes((0.1, 0.07, 0.86, 0.86))
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, linewidth=0.3, alpha=0.5)
        self.ax = ax
        self._hull = Polygon(
            np.zeros((3, 2)),
            closed=True,
            fill=True,
            facecolor=(*to_rgb(HULL_COLOR), 0.08),
            edgecolor=HULL_COLOR,
            linewidth=1.5,
        )
        ax.add_patch(self._hull)
        self._capture = Circle((0.0, 0.0), 1.0, fill=False, color=EVADER_COLOR, linestyle="--")
        ax.add_patch(self._capture)
        self._trails: list[Any] = []
        self._marks: list[Any] = []
        for k in range(n_pursuers + 1):
            evader = k == n_pursuers
            color = EVADER_COLOR if evader else PURSUER_COLOR
            trail = Line2D([], [], color=color, linewidth=1.0)
            mark = Line2D(
                [], [], color=color, marker="o" if evader else "s", markersize=6, linestyle=""
            )
            ax.add_line(trail)
            ax.add_line(mark)
            self._trails.append(trail)
            self._marks.append(mark)
        self._title = ax.set_title("")
        self._history: deque[tuple[NDArray[np.float64], NDArray[np.float64]]] = deque(
            maxlen=TRAIL + 1
        )
        self._limits = np.array([-1.0, 1.0, -1.0, 1.0])
        # "rgb_array" blits: the static part (axes, grid, ticks) is drawn again only when
        # the view changes, the moving artists (and the frame, which a full draw puts over
        # them) every frame, in a full draw's order
        self._moving: list[Any] = []
        self._background: Any = None
        self._background_limits: tuple[float, ...] | None = None
        if mode != "human":
            moving = {id(a) for a in (self._hull, self._capture, *self._trails, *self._marks)}
            moving |= {id(self._title)} | {id(a) for a in ax.spines.values()}
            self._moving = [a for a in ax.get_children() if id(a) in moving]
            self._moving.sort(key=lambda a: a.get_zorder())
            for artist in self._moving:
                artist.set_animated(True)  # a canvas draw leaves them out

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_background"] = None  # a pixel buffer of the canvas: redrawn when needed
        state["_background_limits"] = None
        return state

    def reset(self, pursuers: NDArray[np.float64], evader: NDArray[np.float64], r_c: float) -> None:
        """Start a new episode at these positions (fixes the view)."""
        if self._headless:
            return
        self._history.clear()
        self._capture.set_radius(r_c)
        pts = np.vstack([pursuers, evader[None, :]])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        half = 0.5 * float(np.max(hi - lo)) * 1.1 + r_c
        mid = 0.5 * (lo + hi)
        self._limits = np.array([mid[0] - half, mid[0] + half, mid[1] - half, mid[1] + half])
        self.record(pursuers, evader)

    def record(self, pursuers: NDArray[np.float64], evader: NDArray[np.float64]) -> None:
        """Append the current positions to the trail."""
        if self._headless:
            return
        self._history.append((pursuers.copy(), evader.copy()))

    def render(self, status: str) -> NDArray[np.uint8] | None:
        """Draw the current frame: an ``(H, W, 3)`` uint8 array, or None in ``"human"`` mode."""
        if self._headless:
            return None
        P = np.stack([p for p, _ in self._history])
        E = np.stack([e for _, e in self._history])
        n = P.shape[1]
        for i in range(n):
            self._trails[i].set_data(P[:, i, 0], P[:, i, 1])
            self._marks[i].set_data([P[-1, i, 0]], [P[-1, i, 1]])
        self._trails[-1].set_data(E[:, 0], E[:, 1])
        self._marks[-1].set_data([E[-1, 0]], [E[-1, 1]])
        hull = convex_hull(P[-1])
        self._hull.set_xy(hull if len(hull) >= 3 else np.vstack([hull, hull[:1]]))
        self._capture.set_center((float(E[-1, 0]), float(E[-1, 1])))
        pts = np.vstack([P[-1], E[-1:]])
        lim = self._limits
        lim[0] = min(lim[0], float(pts[:, 0].min()))
        lim[1] = max(lim[1], float(pts[:, 0].max()))
        lim[2] = min(lim[2], float(pts[:, 1].min()))
        lim[3] = max(lim[3], float(pts[:, 1].max()))
        self.ax.set_xlim(lim[0], lim[1])
        self.ax.set_ylim(lim[2], lim[3])
        self._title.set_text(status)
        if self._pyplot is not None:
            self.canvas.draw_idle()
            self._pyplot.pause(1.0 / RENDER_FPS)
            return None
        canvas: Any = self.canvas  # matplotlib's Agg methods are untyped
        view = tuple(float(v) for v in lim)
        if self._background is None or view != self._background_limits:
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.figure.bbox)
            self._background_limits = view
        else:
            canvas.restore_region(self._background)
        renderer = canvas.get_renderer()
        for artist in self._moving:
            artist.draw(renderer)
        rgba = np.asarray(canvas.buffer_rgba())
        frame: NDArray[np.uint8] = np.array(rgba[..., :3])
        return frame

    def close(self) -> None:
        """Release the figure (closes the window in ``"human"`` mode)."""
        if self._pyplot is not None:
            self._pyplot.close(self.figure)
            self._pyplot = None
