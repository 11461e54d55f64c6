"""The natural picture of a results table: a line per controller (or per value of a named
column) for one varied number, a heat map with the pass/fail boundary for two.

A point passes when its status is ``ok`` and, where the table has them, ``diverged`` and ``fell``
are false. Repeats of a point are averaged (a cell passes when every repeat does).
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

from wbcspec.errors import WbcError

__all__ = ["load_table", "plot_table", "table_layout"]


def load_table(path: Path) -> list[dict[str, Any]]:
    """The rows of a results table (.parquet or .csv written by `wbc sweep`)."""
    import pyarrow.parquet as pq

    path = Path(path)
    if not path.is_file():
        raise WbcError(f"{path}: results table not found")
    if path.suffix == ".csv":
        import pyarrow.csv as pcsv

        return pcsv.read_csv(path).to_pylist()
    try:
        return pq.read_table(path).to_pylist()
    except Exception as error:  # pyarrow's errors for a file that is not Parquet
        raise WbcError(f"{path}: not a results table ({error})") from None


def table_layout(rows: list[dict[str, Any]]) -> tuple[list[str], list[str]]:
    """The parameter columns and the metric columns of a results table, from its column order
    (``point, repeat, <parameters>, status, reason, <metrics>, wall_time_s``)."""
    if not rows:
        raise WbcError("the results table has no rows")
    columns = list(rows[0])
    try:
        parameters = columns[columns.index("repeat") + 1 : columns.index("status")]
        metrics = columns[columns.index("reason") + 1 : columns.index("wall_time_s")]
    except ValueError:
        raise WbcError("not a table written by `wbc sweep` (no point/status columns)") from None
    return parameters, metrics


def _passes(row: dict[str, Any]) -> bool:
    return row["status"] == "ok" and not row.get("diverged") and not row.get("fell")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def plot_table(
    rows: list[dict[str, Any]],
    path: Path,
    metric: str | None = None,
    x: str | None = None,
    y: str | None = None,
    title: str = "",
) -> str:
    """Draws the table's picture into a PNG.

    Args:
        rows: the table.
        path: the PNG.
        metric: the metric column to show (default the first numeric one).
        x, y: the varied columns on the axes (default: the numeric columns that vary).
        title: the figure's title.

    Returns:
        What was drawn, in one line.

    Raises:
        WbcError: the table has no numeric varied column or metric to draw.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parameters, metrics = table_layout(rows)
    varying = [p for p in parameters if len({repr(row[p]) for row in rows}) > 1]
    numeric = [p for p in varying if all(_is_number(row[p]) for row in rows)]
    groups = [p for p in varying if p not in numeric]
    axes_columns = [c for c in (x, y) if c is not None] or numeric[:2]
    for column in axes_columns:
        if column not in numeric:
            raise WbcError(
                f"cannot put {column!r} on an axis (numeric varied columns: "
                f"{', '.join(numeric) or 'none'})"
            )
    if not axes_columns:
        raise WbcError("the table has no varied numeric column to draw")
    if metric is None:
        candidates = [m for m in metrics if any(_is_number(row.get(m)) for row in rows)] or metrics
        if not candidates:
            raise WbcError("the table has no metric to draw")
        metric = candidates[0]
    elif metric not in metrics:
        raise WbcError(f"no metric {metric!r} in the table (metrics: {', '.join(metrics)})")

    figure, axis = plt.subplots(figsize=(7.5, 4.8))
    if len(axes_columns) == 1:
        described = _lines(axis, rows, axes_columns[0], metric, groups)
    else:
        described = _heat_map(figure, axis, rows, axes_columns[0], axes_columns[1], metric)
    if title:
        axis.set_title(title)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return described


def _mean(values: list[Any]) -> float:
    numbers = [float(v) for v in values if _is_number(v) and math.isfinite(float(v))]
    return sum(numbers) / len(numbers) if numbers else math.nan


def _log_scale(values: list[float]) -> bool:
    positive = [v for v in values if v > 0]
    return len(positive) == len(values) and max(values) / min(values) >= 20


def _lines(axis, rows, x: str, metric: str, groups: list[str]) -> str:
    series: dict[tuple, dict[float, list[Any]]] = defaultdict(lambda: defaultdict(list))
    failed: dict[tuple, list[float]] = defaultdict(list)
    for row in rows:
        key = tuple(row[g] for g in groups)
        series[key][float(row[x])].append(row.get(metric))
        if not _passes(row):
            failed[key].append(float(row[x]))
    for key, points in series.items():
        xs = sorted(points)
        ys = [_mean(points[value]) for value in xs]
        label = ", ".join(str(part) for part in key) if key else metric
        (line,) = axis.plot(xs, ys, marker="o", label=label)
        if failed[key]:
            axis.plot(
                failed[key],
                [_mean(points[value]) for value in failed[key]],
                "x",
                color=line.get_color(),
                markersize=10,
            )
    all_x = sorted({float(row[x]) for row in rows})
    if _log_scale(all_x):
        axis.set_xscale("log")
    values = [_mean([row.get(metric)]) for row in rows]
    finite = [v for v in values if math.isfinite(v)]
    if finite and _log_scale(finite):
        axis.set_yscale("log")
    axis.set_xlabel(x)
    axis.set_ylabel(metric)
    axis.grid(True, which="both", alpha=0.3)
    axis.legend()
    return f"{metric} against {x}, a line per {', '.join(groups) or 'table'}"


def _heat_map(figure, axis, rows, x: str, y: str, metric: str) -> str:
    import numpy as np

    xs = sorted({float(row[x]) for row in rows})
    ys = sorted({float(row[y]) for row in rows})
    cells: dict[tuple[float, float], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        cells[(float(row[x]), float(row[y]))].append(row)
    grid = np.full((len(ys), len(xs)), np.nan)
    passed = np.zeros((len(ys), len(xs)), dtype=bool)
    for (cx, cy), members in cells.items():
        i, j = ys.index(cy), xs.index(cx)
        grid[i, j] = _mean([member.get(metric) for member in members])
        passed[i, j] = all(_passes(member) for member in members)
    mesh = axis.pcolormesh(_edges(xs), _edges(ys), grid, shading="flat", cmap="viridis")
    figure.colorbar(mesh, ax=axis, label=metric)
    # The pass/fail boundary: the largest passing y of each x (failing cells crossed out).
    boundary = [
        max((ys[i] for i in range(len(ys)) if passed[i, j]), default=np.nan) for j in range(len(xs))
    ]
    axis.step(xs, boundary, where="mid", color="black", linewidth=2, label="largest passing")
    for i in range(len(ys)):
        for j in range(len(xs)):
            if not passed[i, j] and (xs[j], ys[i]) in cells:
                axis.plot(xs[j], ys[i], "x", color="red", markersize=6)
    axis.set_xlabel(x)
    axis.set_ylabel(y)
    axis.legend(loc="upper right")
    return f"{metric} over {x} x {y}, failing points crossed, the largest passing {y} per {x}"


def _edges(values: list[float]) -> list[float]:
    if len(values) == 1:
        return [values[0] - 0.5, values[0] + 0.5]
    middles = [(a + b) / 2 for a, b in itertools.pairwise(values)]
    return [values[0] - (middles[0] - values[0]), *middles, values[-1] + (values[-1] - middles[-1])]
