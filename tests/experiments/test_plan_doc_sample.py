"""The sample plan file of docs/experiments.md loads as it stands (a newcomer copies it)."""

from __future__ import annotations

from pathlib import Path

from encircle.experiments import load_plan

DOC = Path(__file__).resolve().parents[2] / "docs" / "experiments.md"


def test_the_sample_plan_file_loads(tmp_path: Path) -> None:
    text = DOC.read_text(encoding="utf-8")
    block = text.split("## The plan file", 1)[1].split("```toml", 1)[1].split("```", 1)[0]
    path = tmp_path / "my-plan.toml"
    path.write_text(block, encoding="utf-8")
    plan = load_plan(path)
    # 400 seeds x 4 families x 1 team size x 2 speed ratios x 1 norm x 3 strategies x 3 evaders
    assert plan.name == "my-plan"
    assert len(list(plan.episodes())) == 400 * 4 * 1 * 2 * 1 * 3 * 3
    assert plan.axes.evader == ("widest-gap", "random", "lookahead")
