"""The README's Python example runs as written."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_python_examples_run(monkeypatch, capsys) -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has no Python example"
    monkeypatch.chdir(ROOT)
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})
    # The example prints the held hand's error (a few µm) and the hand level's rank.
    printed = capsys.readouterr().out.replace("[", " ").replace("]", " ").split()
    assert printed[-1] == "3"
    error = [float(number) for number in printed[-4:-1]]
    assert 0.0 < max(abs(number) for number in error) < 1e-4, error


def test_behavior_type_table_is_the_registry() -> None:
    """The README's table of behavior types is `python -m wbcspec.tasks`'s: one row per
    registered type, its `TypeDoc`."""
    from wbcspec.tasks import type_names
    from wbcspec.tasks.registry import TYPE_TABLE_HEADER, type_table

    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    start = lines.index(TYPE_TABLE_HEADER[0])
    end = next(index for index in range(start, len(lines)) if not lines[index].startswith("|"))
    table = lines[start:end]
    assert [row.split(" | ")[0].strip("| `") for row in table[2:]] == list(type_names())
    assert "\n".join(table) == type_table()
