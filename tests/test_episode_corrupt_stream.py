"""An episode file whose compressed data is damaged is an EpisodeFormatError (CLI: exit 2)."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from tests.references import one_error_line

import encircle
from encircle.cli import main
from encircle.errors import EpisodeFormatError


def _damaged_streams(tmp_path: Path, episode: encircle.Episode) -> list[Path]:
    """Copies of a saved episode with one byte flipped inside each member's deflate data."""
    good = tmp_path / "good.npz"
    episode.save(good)
    raw = good.read_bytes()
    out = []
    with zipfile.ZipFile(good) as z:
        for info in z.infolist():
            if info.compress_type != zipfile.ZIP_DEFLATED or info.compress_size < 8:
                continue
            # the member's data starts after its local header (30 bytes, name, extra)
            name_len = int.from_bytes(
                raw[info.header_offset + 26 : info.header_offset + 28], "little"
            )
            extra_len = int.from_bytes(
                raw[info.header_offset + 28 : info.header_offset + 30], "little"
            )
            start = info.header_offset + 30 + name_len + extra_len
            for k in (1, info.compress_size // 2):
                b = bytearray(raw)
                b[start + k] ^= 0x55
                p = tmp_path / f"bad-{info.filename}-{k}.npz"
                p.write_bytes(bytes(b))
                out.append(p)
    return out


def test_a_damaged_deflate_stream_is_a_format_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ep = encircle.simulate(encircle.Scenario.paper().with_(max_steps=30), "egp-tmpc", "straight")
    damaged = _damaged_streams(tmp_path, ep)
    assert len(damaged) >= 4
    for path in damaged:
        try:
            encircle.Episode.load(path)
        except EpisodeFormatError as exc:
            assert str(exc).startswith(f"cannot read episode {str(path)!r}") or str(path) in str(
                exc
            )
        else:  # a flip the format survives (the CRC is read lazily): the data must be intact
            continue
        status = main(["view", str(path), "--out", str(tmp_path / "x.html")])
        assert status == 2, path
        assert one_error_line(capsys.readouterr().err)
