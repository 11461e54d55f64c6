"""The README's table of the paper's experiments is the one computed from docs/figures/*.json."""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import pytest

from wbcspec import paper_table

ROOT = Path(__file__).resolve().parent.parent
FIGURES = ROOT / "docs" / "figures"


def test_readme_table_is_the_committed_figures() -> None:
    """A README edited by hand, or figures rerun without the README, fail here: `make figures`."""
    readme = (ROOT / "README.md").read_text()
    assert paper_table.readme_block(readme) == paper_table.table(paper_table.load_figures(FIGURES))


def test_every_experiment_has_its_json_and_plot() -> None:
    for name in {row.experiment for row in paper_table.ROWS}:
        payload = json.loads((FIGURES / f"{name}.json").read_text())
        assert set(payload["controllers"]) == set(paper_table.CONTROLLERS)
        assert (FIGURES / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_table_follows_the_json() -> None:
    figures = paper_table.load_figures(FIGURES)
    changed = copy.deepcopy(figures)
    elbow = changed["elbow_oscillation"]["controllers"]["non_dynamically_consistent"]
    next(b for b in elbow["behaviors"] if b["name"] == "left_elbow")["rms_error"] = 0.123456
    posture = changed["conflicting_posture"]["controllers"]["dynamically_consistent"]
    entry = next(b for b in posture["behaviors"] if b["name"] == "posture")
    entry["initial_error"], entry["final_error"] = 2.0, 0.5
    rows = paper_table.table(changed).splitlines()
    assert "| elbow, RMS error |" in rows[4] and "| 123 mm |" in rows[4]
    assert "| 2.000 → 0.500 rad |" in rows[6]
    assert paper_table.table(changed) != paper_table.table(figures)


def test_a_run_that_diverged_or_fell_says_so_instead_of_its_errors() -> None:
    figures = paper_table.load_figures(FIGURES)
    changed = copy.deepcopy(figures)
    runs = changed["standing_multitask"]["controllers"]
    runs["weighted_qp"].update(diverged=True, diverged_time_s=1.234)
    runs["hierarchical_qp"].update(diverged=False, fell=True, fell_at_s=2.5)
    rows = [row for row in paper_table.table(changed).splitlines() if "CoM, max error" in row]
    assert len(rows) == 1
    assert "| diverged at 1.23 s |" in rows[0] and "| fell at 2.50 s |" in rows[0]


def test_readme_rewrite_keeps_the_rest(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    folder = tmp_path / "figures"
    shutil.copytree(FIGURES, folder)
    readme = tmp_path / "README.md"
    before = f"# title\n\n{paper_table.BEGIN}\nstale\n{paper_table.END}\n\nafter\n"
    readme.write_text(before)
    assert paper_table.main([str(folder), "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith(f"# title\n\n{paper_table.BEGIN}\n\n")
    assert text.endswith(f"\n{paper_table.END}\n\nafter\n")
    assert "stale" not in text
    assert paper_table.readme_block(text) == paper_table.table(paper_table.load_figures(folder))

    (folder / "multitask.json").unlink()
    capsys.readouterr()
    assert paper_table.main([str(folder)]) == 1
    assert "multitask.json not found: run `make figures`" in capsys.readouterr().err
