"""A sweep's output folder: every finished point kept as it finishes, and the table made from them.

Layout of the folder:

- ``sweep.json``: the sweep file's text and a fingerprint of its points (a resumed sweep must be
  the same sweep);
- ``points.jsonl``: one row per finished point, appended and flushed as each finishes, so a
  Ctrl-C or a killed driver loses no finished point;
- ``results.parquet`` and ``results.csv``: the table, one row per point (the last row written of
  each), ordered by point;
- ``summary.json``: counts, time, throughput and the reasons points failed;
- ``recordings/point-N.rrd``: the recorded points.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

from wbcspec.errors import WbcError

__all__ = ["FINISHED", "ResultsFolder", "fingerprint", "write_table"]

FINISHED = ("ok", "failed")
"""Statuses of points that are done: --resume runs the others (lost, or never run)."""

_STATE = "sweep.json"
_LOG = "points.jsonl"


def fingerprint(points_payload: list[Any]) -> str:
    """sha256 of the points (their behavior mappings) and metrics: equal for the same sweep."""
    text = json.dumps(points_payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class ResultsFolder:
    """The output folder of one sweep.

    Args:
        folder: the folder.
        resume: continue the sweep already in it (otherwise the folder must hold no sweep).
        sweep_text: the sweep file's text.
        sweep_fingerprint: the points' fingerprint.

    Raises:
        WbcError: the folder holds another sweep, or (resume) holds none, or is not writable.
    """

    def __init__(self, folder: Path, resume: bool, sweep_text: str, sweep_fingerprint: str):
        self.folder = Path(folder)
        state = self.folder / _STATE
        if resume:
            if not state.is_file():
                raise WbcError(f"{self.folder} holds no sweep to resume (no {_STATE})")
            saved = json.loads(state.read_text(encoding="utf-8"))
            if saved.get("fingerprint") != sweep_fingerprint:
                raise WbcError(
                    f"{self.folder} holds a different sweep (its points or metrics are not this "
                    "file's); choose another -o to run this one"
                )
        elif self.folder.exists() and any(self.folder.iterdir()):
            what = "a sweep" if state.is_file() else "files"
            raise WbcError(
                f"{self.folder} already holds {what}; pass --resume to run what it is missing, "
                "or choose another -o"
            )
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            if not resume:
                state.write_text(
                    json.dumps({"fingerprint": sweep_fingerprint, "sweep_file": sweep_text}) + "\n",
                    encoding="utf-8",
                )
            self._log = (self.folder / _LOG).open("a", encoding="utf-8")
        except OSError as error:
            raise WbcError(f"cannot write to {self.folder}: {error.strerror}") from None

    def rows(self) -> dict[int, dict[str, Any]]:
        """The last row written of each point."""
        rows: dict[int, dict[str, Any]] = {}
        path = self.folder / _LOG
        if not path.is_file():
            return rows
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut short by a kill of the driver: that point is run again
            rows[int(row["point"])] = row
        return rows

    @staticmethod
    def peek_finished(folder: Path) -> set[int]:
        """The finished points of a folder's log, without opening it for writing."""
        rows: dict[int, str] = {}
        path = Path(folder) / _LOG
        for line in path.read_text(encoding="utf-8").splitlines() if path.is_file() else []:
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            rows[int(row["point"])] = row["status"]
        return {index for index, status in rows.items() if status in FINISHED}

    def finished(self) -> set[int]:
        """Points that need no run: done ok or failed."""
        return {index for index, row in self.rows().items() if row["status"] in FINISHED}

    def add(self, row: dict[str, Any]) -> None:
        """Keeps a finished point (written through at once)."""
        self._log.write(json.dumps(row, allow_nan=True) + "\n")
        self._log.flush()

    def close(self) -> None:
        self._log.close()


def _column_values(rows: list[dict[str, Any]], column: str) -> list[Any]:
    values = [row.get(column) for row in rows]
    numbers = [v for v in values if v is not None]
    # A column of ints and floats (values: [1, 2.5]) is a column of floats.
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in numbers)
    if numbers and numeric and any(isinstance(v, float) for v in numbers):
        return [None if v is None else float(v) for v in values]
    return values


def write_table(
    folder: Path, rows: list[dict[str, Any]], columns: list[str], summary: dict[str, Any]
) -> dict[str, Path]:
    """Writes results.parquet, results.csv and summary.json.

    Args:
        folder: the sweep's folder.
        rows: one per point, in point order.
        columns: the columns in order.
        summary: the JSON summary.

    Returns:
        The files written, by kind.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder = Path(folder)
    arrays = {}
    for column in columns:
        values = _column_values(rows, column)
        try:
            arrays[column] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            # Mixed kinds (a parameter of numbers and names): kept as their JSON text.
            arrays[column] = pa.array([None if v is None else json.dumps(v) for v in values])
    table = pa.table(arrays) if arrays else pa.table({})
    parquet = folder / "results.parquet"
    pq.write_table(table, parquet)
    csv_path = folder / "results.csv"
    with csv_path.open("w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_csv_cell(row.get(column)) for column in columns])
    summary_path = folder / "summary.json"
    summary_path.write_text(json.dumps(summary, indent=2, default=str) + "\n", encoding="utf-8")
    return {"parquet": parquet, "csv": csv_path, "summary": summary_path}


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, list | dict):
        return json.dumps(value)
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return str(value)


def failure_reasons(rows: list[dict[str, Any]]) -> dict[str, int]:
    """How many points failed or were lost for each reason."""
    return dict(Counter(row["reason"] for row in rows if row["status"] != "ok"))
