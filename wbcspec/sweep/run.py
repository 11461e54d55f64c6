"""Running a checked sweep into its folder: the points still missing, on an engine, kept as they
finish; then the table."""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wbcspec.errors import WbcError
from wbcspec.sweep.design import RESERVED_COLUMNS, Point, Sweep
from wbcspec.sweep.engines import PointTask, StartCallback
from wbcspec.sweep.results import ResultsFolder, failure_reasons, fingerprint, write_table

__all__ = ["SweepOutcome", "parse_selection", "run_sweep", "sweep_fingerprint"]


@dataclass
class SweepOutcome:
    """What a `run_sweep` call did.

    Attributes:
        rows: the table's rows (every point finished so far, this call's and earlier ones').
        files: the files written, by kind.
        ran: points run by this call.
        skipped: points already finished (resume).
        interrupted: Ctrl-C stopped the sweep.
        wall_time_s: this call's wall time.
    """

    rows: list[dict[str, Any]]
    files: dict[str, Path]
    ran: int
    skipped: int
    interrupted: bool
    wall_time_s: float


def sweep_fingerprint(sweep: Sweep) -> str:
    return fingerprint(
        [
            [[point.index, point.repeat, sweep.point_data(point)] for point in sweep.points],
            sweep.metrics,
        ]
    )


def parse_selection(text: str, sweep: Sweep) -> set[int]:
    """The points ``--record`` selects.

    ``all``; point numbers and ranges (``0,5,10-12``); or ``column=value`` conditions
    (``controller=dynamically_consistent``), a point matching any item of the comma list.

    Raises:
        WbcError: an item is none of these, or names no column.
    """
    if text.strip() == "all":
        return {point.index for point in sweep.points}
    selected: set[int] = set()
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        if "=" in item:
            column, _, wanted = item.partition("=")
            column = column.strip()
            if column not in sweep.columns:
                raise WbcError(
                    f"--record {text}: no column {column!r} (columns: {', '.join(sweep.columns)})"
                )
            selected |= {
                point.index
                for point in sweep.points
                if _matches(point.values[column], wanted.strip())
            }
            continue
        first, _, last = item.partition("-")
        try:
            low = int(first)
            high = int(last) if last else low
        except ValueError:
            raise WbcError(
                f"--record {text}: {item!r} is not a point number, a range such as 3-7, "
                "column=value or all"
            ) from None
        if low < 0 or high < low or high >= len(sweep.points):
            raise WbcError(
                f"--record {text}: {item!r} is outside the points 0-{len(sweep.points) - 1}"
            )
        selected |= set(range(low, high + 1))
    return selected


def _matches(value: Any, wanted: str) -> bool:
    if isinstance(value, int | float) and not isinstance(value, bool):
        try:
            return abs(float(wanted) - float(value)) <= 1e-9 * max(1.0, abs(float(value)))
        except ValueError:
            return False
    return str(value) == wanted


def _task(sweep: Sweep, point: Point, recording: Path | None) -> PointTask:
    return PointTask(
        index=point.index,
        repeat=point.repeat,
        values=dict(point.values),
        behavior_path=str(sweep.behavior_path.resolve()),
        data=sweep.point_data(point),
        metrics=tuple(sweep.metrics),
        recording=None if recording is None else str(recording.resolve()),
    )


def table_columns(sweep: Sweep) -> list[str]:
    point, repeat, status, reason, wall = RESERVED_COLUMNS
    return [point, repeat, *sweep.columns, status, reason, *sweep.metrics, wall]


def run_sweep(
    sweep: Sweep,
    folder: Path,
    engine,
    resume: bool = False,
    record: set[int] | None = None,
    on_result: Callable[[dict[str, Any]], None] | None = None,
    on_start: StartCallback | None = None,
) -> SweepOutcome:
    """Runs the sweep's missing points and writes the table (also after a Ctrl-C).

    Args:
        sweep: the checked sweep.
        folder: its output folder.
        engine: a `LocalEngine` or `RayEngine`.
        resume: continue the sweep already in the folder.
        record: the points to record.
        on_result: called with each row as it finishes (the progress bar).
        on_start: called with each task and its worker's process id as it starts (local).

    Raises:
        WbcError: the folder cannot be used (see `ResultsFolder`).
    """
    started = time.perf_counter()
    store = ResultsFolder(
        folder, resume, sweep.path.read_text(encoding="utf-8"), sweep_fingerprint(sweep)
    )
    finished = store.finished() if resume else set()
    record = record or set()
    todo = [
        _task(
            sweep,
            point,
            Path(folder) / "recordings" / f"point-{point.index}.rrd"
            if point.index in record
            else None,
        )
        for point in sweep.points
        if point.index not in finished
    ]

    def keep(row: dict[str, Any]) -> None:
        store.add(row)
        if on_result is not None:
            on_result(row)

    interrupted = False
    ran = 0
    try:
        counting = _Counting(keep)
        engine.run(todo, counting, on_start)
        ran = counting.count
    except KeyboardInterrupt:
        interrupted = True
        ran = counting.count
    finally:
        store.close()
    wall = time.perf_counter() - started
    by_point = store.rows()
    rows = [by_point[index] for index in sorted(by_point)]
    statuses = [row["status"] for row in rows]
    summary = {
        "sweep_file": str(sweep.path),
        "behavior_file": str(sweep.behavior_path),
        "engine": engine.description,
        "points": len(sweep.points),
        "ok": statuses.count("ok"),
        "failed": statuses.count("failed"),
        "lost": statuses.count("lost"),
        "missing": len(sweep.points) - len(rows),
        "ran_this_time": ran,
        "interrupted": interrupted,
        "wall_time_s": wall,
        **_throughput(counting, started, getattr(engine, "workers", None)),
        "reasons": failure_reasons(rows),
        "columns": sweep.columns,
        "metrics": sweep.metrics,
    }
    files = write_table(Path(folder), rows, table_columns(sweep), summary)
    return SweepOutcome(rows, files, ran, len(finished), interrupted, wall)


def _throughput(counting: _Counting, started: float, workers: int | None) -> dict[str, Any]:
    """Points per second once the workers are up, and the time each point costs beyond its run.

    The start-up (workers spawned, a cluster connected) ends when the first point began. After
    it, n points on w workers in a time T cost w T / n each; the point itself took its
    ``wall_time_s`` (compile and run, timed in the worker), so the difference is the engine's
    overhead per point (sending the point, scheduling, the row back), plus the idle time of
    workers waiting for the last points.
    """
    if counting.first_began is None or counting.last_finished is None:
        return {"startup_s": None, "points_per_second": None}
    working = counting.last_finished - counting.first_began
    figures: dict[str, Any] = {
        "startup_s": counting.first_began - started,
        "points_per_second": counting.count / working if working > 0 else None,
        "mean_point_wall_time_s": statistics.fmean(counting.point_times),
    }
    if workers and counting.count:
        figures["workers"] = workers
        figures["cost_per_point_s"] = workers * working / counting.count
        figures["overhead_per_point_s"] = (
            figures["cost_per_point_s"] - figures["mean_point_wall_time_s"]
        )
    return figures


class _Counting:
    """Counts the rows, and times the start-up: when the first point began [s, perf_counter]."""

    def __init__(self, keep: Callable[[dict[str, Any]], None]) -> None:
        self.keep = keep
        self.count = 0
        self.first_began: float | None = None
        self.last_finished: float | None = None
        self.point_times: list[float] = []

    def __call__(self, row: dict[str, Any]) -> None:
        now = time.perf_counter()
        wall = row.get("wall_time_s")
        if isinstance(wall, float) and math.isfinite(wall):
            self.point_times.append(wall)
            if self.first_began is None:
                self.first_began = now - wall
        self.last_finished = now
        self.count += 1
        self.keep(row)
