"""Animations: frame schedule, fast frames against full draws, GIF and MP4 content, errors, CLI."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import encircle
from encircle.cli import main
from encircle.errors import EncoderUnavailableError, ValidationError
from encircle.scenario import Scenario
from encircle.viz import animate as animate_module
from encircle.viz.animate import (
    animate_episode,
    find_ffmpeg,
    frame_count,
    frame_times,
    render_frames,
)
from encircle.viz.plots import EVADER_COLOR


@pytest.fixture(scope="module")
def short() -> encircle.Episode:
    """Seven steps of the paper game (egp-tmpc: sectors, guardians and a chaser)."""
    return encircle.simulate(Scenario.paper(), "egp-tmpc", "straight", seed=0, max_steps=7)


@pytest.fixture(scope="module")
def rendered(short: encircle.Episode) -> list[np.ndarray]:
    """The blitted frames of ``short`` at stride 2, 43 dpi (t = 0, 2, 4, 6, 7; 275 pixels)."""
    return list(render_frames(short, 2, dpi=43))


def _gif_frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        assert im.format == "GIF"
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
        return frames


def test_frame_schedule_hand_checked() -> None:
    np.testing.assert_array_equal(frame_times(10, 3), [0, 3, 6, 9, 10])
    np.testing.assert_array_equal(frame_times(9, 3), [0, 3, 6, 9])
    np.testing.assert_array_equal(frame_times(0, 4), [0])
    np.testing.assert_array_equal(frame_times(5), [0, 1, 2, 3, 4, 5])
    for steps in range(0, 30):
        for stride in range(1, 8):
            assert frame_count(steps, stride) == len(frame_times(steps, stride))
    assert frame_count(10, 3) == 5 and frame_count(0, 1) == 1
    for bad in (0, -2, True, 1.5):
        with pytest.raises(ValidationError, match="stride"):
            frame_times(5, bad)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="steps"):
        frame_count(-1, 1)


def test_gif_has_the_expected_frames(
    short: encircle.Episode,
    rendered: list[np.ndarray],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert short.steps == 7
    path = animate_episode(short, tmp_path / "sub" / "short.gif", fps=5, stride=2, dpi=43)
    assert path == tmp_path / "sub" / "short.gif"
    assert capsys.readouterr().err == ""  # no progress bar off a terminal
    frames = _gif_frames(path)
    assert len(frames) == frame_count(7, 2) == 5
    assert frames[0].shape == (275, 275, 3)  # int(6.4 in * 43 dpi)
    # the time counter (at least) changes from frame to frame
    assert all(not np.array_equal(a, b) for a, b in itertools.pairwise(frames))
    with Image.open(path) as im:
        assert im.info.get("duration") == 200  # 5 fps
    # each decoded frame is the rendered frame, up to the 256-colour palette
    for got, want in zip(frames, rendered, strict=True):
        d = _diff(got, want)
        assert np.mean(d) < 0.25  # a shifted white alone would give ~3
        assert np.percentile(d, 99.9) <= 24
        assert np.all(got[0, 0] == 255)  # the white margin stays white
    blue = np.array([int(EVADER_COLOR[k : k + 2], 16) for k in (1, 3, 5)])
    assert np.sum(np.all(np.abs(frames[-1].astype(int) - blue) <= 12, axis=-1)) > 10
    # same episode, same bytes
    again = animate_episode(short, tmp_path / "again.gif", fps=5, stride=2, dpi=43)
    assert again.read_bytes() == path.read_bytes()


def test_gif_follow_view_and_single_frame(tmp_path: Path) -> None:
    sc = Scenario(pursuers=[[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [0.0, -3.0]], evader=[0.0, 0.0])
    caught = encircle.simulate(sc, "direct-charge", "straight", seed=0)
    assert caught.steps == 0 and caught.capture_step == 0
    assert len(_gif_frames(animate_episode(caught, tmp_path / "one.gif", dpi=20))) == 1
    dc = encircle.simulate(Scenario.paper(), "direct-charge", "widest-gap", seed=0, max_steps=4)
    path = animate_episode(dc, tmp_path / "follow.gif", dpi=20, view="follow")
    assert len(_gif_frames(path)) == 5


def test_mp4_when_an_encoder_exists(
    short: encircle.Episode, rendered: list[np.ndarray], tmp_path: Path
) -> None:
    import imageio_ffmpeg  # the test extra installs encircle[anim]

    assert find_ffmpeg() is not None
    # 6.4 in at 43 dpi is 275 pixels: H.264 needs even sides, the last row/column goes
    path = animate_episode(short, tmp_path / "short.mp4", fps=4, stride=2, dpi=43)
    data = path.read_bytes()
    assert len(data) > 1_000
    assert data[4:8] == b"ftyp"  # ISO base media file (MP4) header box
    reader = imageio_ffmpeg.read_frames(str(path))
    assert tuple(next(reader)["size"]) == (274, 274)
    decoded = [np.frombuffer(f, dtype=np.uint8).reshape(274, 274, 3) for f in reader]
    assert rendered[0].shape == (275, 275, 3)
    assert len(decoded) == len(rendered) == frame_count(short.steps, 2) == 5
    for got, want in zip(decoded, rendered, strict=True):
        # lossy (H.264, 4:2:0 chroma), but the picture, its orientation and colours hold
        assert np.mean(_diff(got, want[:274, :274])) < 4.0


def test_mp4_without_encoder_is_a_clear_error(
    short: encircle.Episode,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setattr(animate_module, "find_ffmpeg", lambda: None)
    target = tmp_path / "x.mp4"
    with pytest.raises(EncoderUnavailableError, match=r"cannot write MP4, no ffmpeg encoder"):
        animate_episode(short, target)
    assert not target.exists()
    npz = short.save(tmp_path / "short.npz")
    assert main(["animate", str(npz), "--out", str(target)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("encircle: error: path ")
    assert "ffmpeg" in err[0] and "encircle[anim]" in err[0]


def test_bad_arguments(short: encircle.Episode, tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match=r"unknown animation format '\.avi'"):
        animate_episode(short, tmp_path / "a.avi")
    with pytest.raises(ValidationError, match="fps"):
        animate_episode(short, tmp_path / "a.gif", fps=0)
    with pytest.raises(ValidationError, match="view"):
        animate_episode(short, tmp_path / "a.gif", view="zoom")
    with pytest.raises(ValidationError, match="episode"):
        animate_episode("short.npz", tmp_path / "a.gif")  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_animate_command(
    short: encircle.Episode, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    npz = short.save(tmp_path / "short.npz")
    assert main(["animate", str(npz), "--stride", "3", "--dpi", "30", "--fps", "4"]) == 0
    gif = tmp_path / "short.gif"
    assert capsys.readouterr().out.strip() == f"wrote {gif} (4 frames)"
    assert len(_gif_frames(gif)) == frame_count(7, 3) == 4
    assert main(["animate", str(tmp_path / "missing.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("encircle: error: ")


def test_find_ffmpeg_prefers_imageio_then_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import imageio_ffmpeg

    assert find_ffmpeg() == imageio_ffmpeg.get_ffmpeg_exe()
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # the import now fails
    fake = tmp_path / "ffmpeg"
    fake.write_text("#!/bin/sh\nexit 0\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", str(tmp_path))
    assert find_ffmpeg() == str(fake)
    monkeypatch.setenv("PATH", str(tmp_path / "nowhere"))
    assert find_ffmpeg() is None


def _diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=-1)


def _close_to_full_draw(fast: np.ndarray, full: np.ndarray) -> None:
    assert fast.shape == full.shape and fast.dtype == full.dtype == np.uint8
    d = _diff(fast, full)
    # the only differences: the grid under (not over) rays and trails, and one level of
    # rounding in the composited legend and status box
    assert np.mean(d > 1) < 0.01
    assert np.mean(d) < 0.2


def test_blitted_frames_match_full_draws(
    short: encircle.Episode, rendered: list[np.ndarray]
) -> None:
    full = list(render_frames(short, 7, dpi=43, blit=False))  # t = 0 and 7
    assert len(full) == 2
    _close_to_full_draw(rendered[0], full[0])
    _close_to_full_draw(rendered[-1], full[-1])
    # the frames show the game moving (not one frame repeated)
    assert all(_diff(a, b).max() > 64 for a, b in itertools.pairwise(rendered))


@pytest.mark.slow
def test_blitted_frames_match_full_draws_when_following(short: encircle.Episode) -> None:
    fast = list(render_frames(short, 3, dpi=40, view="follow"))
    full = list(render_frames(short, 3, dpi=40, view="follow", blit=False))
    assert len(fast) == len(full) == 4
    for a, b in zip(fast, full, strict=True):
        _close_to_full_draw(a, b)


def test_failed_encoding_leaves_no_file(
    short: encircle.Episode, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    broken = tmp_path / "ffmpeg"
    broken.write_text("#!/bin/sh\necho 'Unknown encoder h264' >&2\nexit 1\n")
    broken.chmod(0o755)
    monkeypatch.setattr(animate_module, "find_ffmpeg", lambda: str(broken))
    target = tmp_path / "out.mp4"
    with pytest.raises(EncoderUnavailableError, match="ffmpeg failed: Unknown encoder h264"):
        animate_episode(short, target, dpi=20)
    assert not target.exists()


def test_progress_bar_when_asked(
    short: encircle.Episode, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    animate_episode(short, tmp_path / "shown.gif", stride=4, dpi=20, progress=True)
    err = capsys.readouterr().err
    n = frame_count(short.steps, 4)
    assert "animate shown.gif" in err and f"{n}/{n}" in err


def test_rays_are_the_partition_held_at_each_step(short: encircle.Episode) -> None:
    import dataclasses
    import math

    from matplotlib.figure import Figure

    info = dict(short.info)
    held, egp = info["partition"], info["egp"]
    # the centred partition of t = 0 is not the EGP's (the run summary prints it)
    assert abs(held["start"] - egp["start"]) > 1e-3
    later = {"t": 4, "start": held["start"] + 0.25, "widths": held["widths"]}
    info["partitions"] = [*info["partitions"], later]
    ep = dataclasses.replace(short, info=info)
    frames = animate_module._Frames(ep, Figure(), "shared")

    def drawn(t: int) -> list[float]:
        frames.update(t)
        e = ep.evader[t]
        out = []
        for line in frames.ray_lines:
            x, y = line.get_data()
            out.append(math.atan2(y[1] - e[1], x[1] - e[0]))
        return out

    def want(p: dict) -> list[float]:
        rays = p["start"] + np.concatenate([[0.0], np.cumsum(p["widths"][:-1])])
        return [math.atan2(math.sin(a), math.cos(a)) for a in rays]

    assert np.allclose(drawn(0), want(held), atol=1e-9)
    assert np.allclose(drawn(3), want(held), atol=1e-9)
    assert np.allclose(drawn(5), want(later), atol=1e-9)
    assert frames.rays_label == "sectors held"
    # an episode without a recorded partition draws the EGP's rays
    bare = dataclasses.replace(
        short, info={k: v for k, v in short.info.items() if k not in ("partition", "partitions")}
    )
    plain = animate_module._Frames(bare, Figure(), "shared")
    assert plain.rays_label == "EGP sectors"
    assert np.allclose(
        [math.atan2(math.sin(a), math.cos(a)) for a in plain.rays], want(egp), atol=1e-9
    )
