"""Errors over time, one axis per behavior, one curve per controller (the paper's Figs. 5-8).

The same figure from a run's results (`wbc run --plot`, `wbc compare controllers --plot`) and
from a recording (`wbc plot FILE.rrd`): each axis is titled with the behavior's priority, name and
type, in the unit the CLI shows (mm, rad); intervals where a behavior does not act (its schedule
has not begun, or a barrier is outside its zone: its error is then exactly 0) are shaded. The
figure is `FIGURE_WIDTH_PX` wide with the legend above the axes, outside the curves.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wbcspec.recording.paths import BARRIER_TYPES, run_color, run_label
from wbcspec.recording.reader import BehaviorErrors, RunErrors, read_errors
from wbcspec.units import display_scale, display_unit

FIGURE_WIDTH_PX = 1600
DPI = 100
AXIS_HEIGHT_IN = 1.9
HEADER_IN = 1.1
FONT_SIZE = 13
INACTIVE_COLOR = "0.6"
PHASE_BAND_COLOR = "tab:blue"
LINE_STYLES = ("-", "--", "-.", ":")


def runs_from_results(results: dict) -> list[RunErrors]:
    """The runs of `run_behavior` results (controller name -> `RunResult`), in display units."""
    runs = []
    for index, (name, result) in enumerate(results.items()):
        times = np.asarray(result.times, dtype=float)
        run = RunErrors(name, run_label(name), run_color(name, index))
        for series in result.behaviors:
            run.behaviors.append(
                BehaviorErrors(
                    series.name,
                    series.type_name,
                    series.priority,
                    display_unit(series.unit),
                    times,
                    np.asarray(series.errors, dtype=float) * display_scale(series.unit),
                )
            )
        runs.append(run)
    return runs


def inactive(behavior: BehaviorErrors) -> np.ndarray:
    """Per sample, whether the behavior does not act: not started, or a barrier outside its
    zone (its error, the depth inside the zone, is exactly 0 there)."""
    errors = behavior.errors
    idle = ~np.isfinite(errors)
    if behavior.type_name in BARRIER_TYPES:
        idle |= errors == 0.0
    return idle


def _intervals(times: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Time intervals [start, end] over which ``mask`` holds."""
    if not mask.any():
        return []
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    step = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
    return [(times[a], times[b] + step) for a, b in zip(starts, stops, strict=True)]


def _mark_phases(axes, phases: list[dict]) -> None:
    """A sequence's phases: a dashed line at each transition, the phase names above the top
    axis, every other phase on a light band."""
    from matplotlib.transforms import blended_transform_factory

    for index, phase in enumerate(phases):
        start, end = phase["start_s"], phase["end_s"]
        for axis in axes:
            if index:
                axis.axvline(start, color="0.3", linestyle="--", linewidth=1.0)
            if index % 2:
                axis.axvspan(start, end, color=PHASE_BAND_COLOR, alpha=0.12, linewidth=0)
        top = axes[0]
        # Inside the top axis: above it sit the behavior's title and its largest errors.
        top.text(
            (start + end) / 2.0,
            0.95,
            phase["name"],
            transform=blended_transform_factory(top.transData, top.transAxes),
            ha="center",
            va="top",
            fontsize=12,
            color="0.25",
            bbox={"facecolor": "white", "alpha": 0.7, "linewidth": 0, "pad": 1.5},
        )


def plot_runs(title: str, runs: list[RunErrors], path: Path, phases: list[dict] | None = None):
    """Write the figure as a PNG; returns the matplotlib figure (closed), one axis per behavior.

    Args:
        title: the figure's title (the behavior file's name).
        runs: one or more runs of the same behaviors (supports, priority < 0, are left out).
        path: PNG file to write.
        phases: a sequence's phases as the metrics list them (name, start_s, end_s), marked
            on every axis.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    names = [b.name for b in runs[0].behaviors if b.priority >= 0]
    count = max(1, len(names))
    width = FIGURE_WIDTH_PX / DPI
    with plt.rc_context({"font.size": FONT_SIZE}):
        figure, axes = plt.subplots(
            count,
            1,
            figsize=(width, HEADER_IN + AXIS_HEIGHT_IN * count),
            sharex=True,
            squeeze=False,
            layout="constrained",
        )
        axes = axes[:, 0]
        handles = {}
        for axis, name in zip(axes, names, strict=False):
            series = [
                next(b for b in run.behaviors if b.name == name)
                for run in runs
                if any(b.name == name for b in run.behaviors)
            ]
            first = series[0]
            idle_everywhere = None
            for index, (run, behavior) in enumerate(zip(runs, series, strict=True)):
                color = np.array(run.color) / 255.0
                # A dash pattern per run keeps curves that coincide (the hierarchical QP on the
                # paper's controller) visible.
                (line,) = axis.plot(
                    behavior.times,
                    behavior.errors,
                    color=color,
                    linewidth=1.8,
                    linestyle=LINE_STYLES[index % len(LINE_STYLES)],
                )
                handles.setdefault(run.label, line)
                idle = inactive(behavior)
                idle_everywhere = (
                    idle
                    if idle_everywhere is None
                    # Runs of different lengths (one diverged): idle where all are, up to the
                    # shortest.
                    else idle_everywhere[: len(idle)] & idle[: len(idle_everywhere)]
                )
            assert idle_everywhere is not None, "every axis draws one run at least"
            spans = _intervals(first.times[: len(idle_everywhere)], idle_everywhere)
            for start, stop in spans:
                axis.axvspan(start, stop, color=INACTIVE_COLOR, alpha=0.25, linewidth=0)
            if spans:
                handles.setdefault("inactive", Patch(color=INACTIVE_COLOR, alpha=0.25))
            if idle_everywhere.all():
                why = "outside its zone" if first.type_name in BARRIER_TYPES else "not started"
                axis.text(
                    0.5,
                    0.7,
                    f"never acted ({why})",
                    transform=axis.transAxes,
                    ha="center",
                    va="center",
                    color="0.35",
                )
            axis.set_title(
                f"P{first.priority}  {first.name}  ({first.type_name})", loc="left", fontsize=14
            )
            # The largest error of each run, so that a curve flattened by another reads too.
            largest = [
                f"{run.label} {np.nanmax(behavior.errors):.3g}"
                if len(runs) > 1
                else f"{np.nanmax(behavior.errors):.3g}"
                for run, behavior in zip(runs, series, strict=True)
                if np.isfinite(behavior.errors).any()
            ]
            if largest:
                axis.set_title(f"max: {' · '.join(largest)} {first.unit}", loc="right", fontsize=12)
            axis.set_ylabel(f"|e| [{first.unit}]")
            axis.grid(True, alpha=0.3)
            axis.margins(x=0)
        if phases:
            _mark_phases(axes, phases)
        axes[-1].set_xlabel("time [s]")
        figure.suptitle(f"{title}: behavior errors", fontsize=16, x=0.01, ha="left")
        labels = list(handles)
        figure.legend(
            [handles[label] for label in labels],
            labels,
            loc="outside upper right",
            ncol=len(labels),
            frameon=False,
        )
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=DPI)
        plt.close(figure)
    return figure


def plot_errors(compiled, results: dict, path: Path):
    """The figure of a run or a comparison (controller name -> `RunResult`), as a PNG."""
    first = next(iter(results.values()))
    phases = first.metrics.get("phases")
    return plot_runs(compiled.name, runs_from_results(results), path, phases)


def plot_recording(recording: Path, path: Path):
    """The figure of a recording (a run or a comparison), as a PNG; returns the figure.

    Raises:
        WbcError: the file is not a wbc recording.
    """
    properties, runs = read_errors(recording)
    title = Path(properties.get("behavior_file", recording.name)).stem
    return plot_runs(title, runs, path, runs[0].phases or None)
