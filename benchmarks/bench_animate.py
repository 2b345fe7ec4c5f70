"""Milliseconds per animation frame for the paper episode, and how close the fast frames are.

Run from the repository root::

    python benchmarks/bench_animate.py                 # GIF and MP4, shared view, all frames
    python benchmarks/bench_animate.py --stride 5 --follow --png out/frames

Prints, for the paper episode (``Scenario.paper("2")``, egp-tmpc vs widest-gap, seed 0):

* the wall and CPU time of :func:`encircle.viz.animate.animate_episode` per frame, GIF and
  MP4 (file written, progress bar off; the CPU time is this process's, so without ffmpeg's
  own encoding), with ``--follow`` also the follow view;
* the same frames written the way the animation was written before (matplotlib's
  ``PillowWriter``/``FFMpegWriter``, ``grab_frame``: a full draw per frame, and for GIF an
  adaptive palette per frame at the end), on every ``--legacy-stride``-th step;
* drawing alone (:func:`~encircle.viz.animate.render_frames`), blitted and from scratch
  (``blit=False``, a full matplotlib draw per frame, what the animation did before);
* the largest per-channel difference between the blitted and the full-draw frames, and the
  share of pixels that differ at all (the grid is under the moving artists when blitting);
* with ``--png DIR``: a few frames of each kind as PNG files to look at.

Wall times include the waits for a core on a shared machine; the CPU times much less so.
Compare rows of one run.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import encircle
from encircle.viz.animate import (
    _FramePainter,
    animate_episode,
    find_ffmpeg,
    frame_count,
    frame_times,
    render_frames,
)


def _episode() -> encircle.Episode:
    return encircle.simulate(encircle.Scenario.paper("2"), "egp-tmpc", "widest-gap", seed=0)


def _legacy(ep: encircle.Episode, path: Path, stride: int, view: str, dpi: int) -> None:
    """The animation as written before: matplotlib's writers, a full draw per frame."""
    import matplotlib as mpl
    from matplotlib.animation import AbstractMovieWriter, FFMpegWriter, PillowWriter

    painter = _FramePainter(ep, view, dpi, blit=False)  # nothing animated: full draws
    writer: AbstractMovieWriter
    rc: Any = {}  # matplotlib's stubs type the keys as a Literal of every rcParam
    if path.suffix == ".mp4":
        rc["animation.ffmpeg_path"] = find_ffmpeg()
        writer = FFMpegWriter(fps=10, codec="h264")
    else:
        writer = PillowWriter(fps=10)
    with mpl.rc_context(rc), writer.saving(painter.canvas.figure, str(path), dpi):
        for t in frame_times(ep.steps, stride):
            painter.frames.update(int(t))
            writer.grab_frame()


def _time_file(
    ep: encircle.Episode, suffix: str, stride: int, view: str, dpi: int, legacy: bool = False
) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / f"paper{suffix}"
        start, cpu = time.perf_counter(), time.process_time()
        if legacy:
            _legacy(ep, target, stride, view, dpi)
        else:
            animate_episode(ep, target, stride=stride, view=view, dpi=dpi, progress=False)
        elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
        size = target.stat().st_size
    n = frame_count(ep.steps, stride)
    label = "before (mpl writers)" if legacy else "animate_episode"
    print(
        f"  {label:<20} {suffix:<4} {view:<6} {n:4d} frames  {elapsed:7.2f} s  "
        f"{1000 * elapsed / n:7.1f} ms/frame wall  {1000 * cpu / n:7.1f} ms/frame CPU  "
        f"({size / 1e6:.2f} MB)"
    )
    return elapsed / n


def _time_draw(ep: encircle.Episode, stride: int, view: str, dpi: int, blit: bool) -> float:
    n = frame_count(ep.steps, stride)
    start = time.perf_counter()
    for _ in render_frames(ep, stride, dpi=dpi, view=view, blit=blit):
        pass
    elapsed = time.perf_counter() - start
    label = "blitted" if blit else "full draw"
    print(
        f"  render_frames   {label:<9} {view:<6} {n:4d} frames  {1000 * elapsed / n:7.1f} ms/frame"
    )
    return elapsed / n


def _compare(ep: encircle.Episode, stride: int, view: str, dpi: int, png: Path | None) -> None:
    fast = render_frames(ep, stride, dpi=dpi, view=view)
    full = render_frames(ep, stride, dpi=dpi, view=view, blit=False)
    worst = 0
    share = 0.0
    times = frame_times(ep.steps, stride)
    show = {int(times[0]), int(times[len(times) // 2]), int(times[-1])}
    for t, a, b in zip(times, fast, full, strict=True):
        diff = np.abs(a.astype(np.int16) - b.astype(np.int16))
        worst = max(worst, int(diff.max()))
        share = max(share, float(np.mean(diff.max(axis=-1) > 0)))
        if png is not None and int(t) in show:
            from PIL import Image

            png.mkdir(parents=True, exist_ok=True)
            Image.fromarray(a).save(png / f"{view}_t{int(t):03d}_blit.png")
            Image.fromarray(b).save(png / f"{view}_t{int(t):03d}_full.png")
            Image.fromarray(np.uint8(np.minimum(255, 8 * diff.max(axis=-1)))).save(
                png / f"{view}_t{int(t):03d}_diff_x8.png"
            )
    print(
        f"  blitted vs full draw ({view}): largest channel difference {worst}/255, "
        f"at most {100 * share:.2f}% of the pixels differ"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stride", type=int, default=1)
    parser.add_argument("--dpi", type=int, default=100)
    parser.add_argument("--follow", action="store_true", help="also time the follow view")
    parser.add_argument("--png", type=Path, help="write a few frames of each kind here")
    parser.add_argument("--no-full", action="store_true", help="skip the before/full-draw rows")
    parser.add_argument("--legacy-stride", type=int, default=5, help="stride of the before rows")
    args = parser.parse_args()
    ep = _episode()
    print(f"paper episode: {ep.steps} steps, {frame_count(ep.steps, args.stride)} frames")
    views = ["shared", "follow"] if args.follow else ["shared"]
    for view in views:
        for suffix in (".gif", ".mp4"):
            _time_file(ep, suffix, args.stride, view, args.dpi)
            if not args.no_full:
                _time_file(ep, suffix, args.legacy_stride, view, args.dpi, legacy=True)
        _time_draw(ep, args.stride, view, args.dpi, blit=True)
        if not args.no_full:
            _time_draw(ep, max(args.stride, 10), view, args.dpi, blit=False)
            _compare(ep, max(args.stride, 10), view, args.dpi, args.png)


if __name__ == "__main__":
    main()
