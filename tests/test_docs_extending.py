"""The Python blocks of ``docs/extending.md`` run on their own, and print what the page says.

Each block runs alone in a fresh interpreter, except the blocks the page introduces as
continuing an earlier one (these run after the blocks they name); the block of "Changing the
partition, the cost, the norm" must print exactly the ``text`` block that follows it.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "extending.md"
CONTINUES = "continues the"
BLOCK = re.compile(r"(?P<lead>[^\n]*\n[^\n]*\n)\n```python\n(?P<code>.*?)```", re.DOTALL)


def _blocks() -> list[tuple[str, str]]:
    """``(the two lines before the block, the block)`` for each runnable Python block."""
    text = PAGE.read_text(encoding="utf-8")
    return [(m["lead"], m["code"]) for m in BLOCK.finditer(text) if not m["code"].startswith(">>>")]


def _run(code: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    script = tmp_path / "block.py"
    script.write_text(code, encoding="utf-8")
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), MPLBACKEND="Agg")
    return subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        env=env,
    )


def test_the_page_has_standalone_and_continued_blocks() -> None:
    blocks = _blocks()
    assert len(blocks) >= 6
    continued = [lead for lead, _ in blocks if CONTINUES in lead]
    assert len(continued) == 2  # the registered squeeze, the contract checks
    assert CONTINUES not in blocks[0][0]


@pytest.mark.parametrize("index", range(len(_blocks())))
def test_a_block_runs(index: int, tmp_path: Path) -> None:
    blocks = _blocks()
    lead, code = blocks[index]
    if CONTINUES in lead:
        # run after every earlier block (they define and register what it uses)
        code = "\n".join(c for _, c in blocks[:index]) + "\n" + code
    else:
        for name in ("Squeeze", "Jitter"):
            # a standalone block that uses a class defines it itself
            assert f"{name}(" not in code or f"class {name}" in code
    result = _run(code, tmp_path)
    assert result.returncode == 0, result.stderr[-4000:]


def test_the_partition_cost_norm_block_prints_what_the_page_shows(tmp_path: Path) -> None:
    text = PAGE.read_text(encoding="utf-8")
    section = text.split("## Changing the partition, the cost, the norm", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.DOTALL)
    shown = re.search(r"prints\n\n```text\n(.*?)```", section, re.DOTALL)
    assert code is not None and shown is not None
    result = _run(code[1], tmp_path)
    assert result.returncode == 0, result.stderr[-4000:]
    assert result.stdout == shown[1]
    lines = result.stdout.splitlines()
    assert len(lines) == 6
    # five sectors leave no chaser; the paper's rays start at 0; the coupled Q changes the game
    assert lines[1].startswith("5 sectors: guardians [0, 1, 4, 2, 3]")
    assert "first ray 0.0°" in lines[2]
    assert lines[4].split("step ")[1] != lines[0].split("step ")[1]
    assert lines[5].split("step ")[1] == lines[0].split("step ")[1]
