"""The default layout of a recording: what the run was for, at a glance.

* the 3D view(s), framed on the robot (one per run in a comparison, named with its colour);
* one plot per behavior, its error in the unit the CLI shows (mm, rad), titled with its
  priority (``P1 left_elbow [mm]``);
* tabs below: levels (rank and dropped directions as steps; log₁₀ σ_min on its own), supports
  (floating base: normal forces [N], friction-cone ratio, sole displacement [mm]), joint angles,
  speeds and torques per limb with their limits, and the run's events (a joint reaching its
  limit).

Side panels start collapsed; every view lists its entities by explicit path, so a comparison's
views hold both runs' series.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import rerun.blueprint as rrb

from wbcspec.recording.meta import TaskMeta
from wbcspec.recording.paths import BARRIER_TYPES, COLOR_NAMES, part, root, run_color, run_label
from wbcspec.recording.scene import SceneFrame
from wbcspec.units import display_unit

SCENE_ENTITIES = ("world", "scene", "contacts", "pushes", "support")
"""A run's entities the 3D view draws (the rest are time series)."""


@dataclass(frozen=True)
class RunLayout:
    """What the blueprint shows of a run (the same for every run of a comparison).

    Attributes:
        tasks: the behaviors, supports first (priority -1).
        levels: the levels' priorities.
        limbs: joint names grouped by limb, with the limb's label.
        supports: the supports' names (floating base).
        frame: the scene's framing (camera).
    """

    tasks: Sequence[TaskMeta] = ()
    levels: Sequence[int] = ()
    limbs: Sequence[tuple[str, Sequence[str]]] = ()
    supports: Sequence[str] = ()
    frame: SceneFrame | None = None


def behavior_title(meta: TaskMeta) -> str:
    """A behavior plot's title: priority, name and unit, e.g. ``P1 left_elbow [mm]``; a barrier's
    says that its error is 0 while it does not act (outside its zone)."""
    title = f"P{meta.priority} {meta.name} [{display_unit(meta.unit)}]"
    if meta.type_name in BARRIER_TYPES:
        title += " (0: outside its zone, idle)"
    return title


def _series_view(name: str, paths: list[str], legend: bool = False, **kwargs) -> rrb.View:
    return rrb.TimeSeriesView(
        name=name,
        origin="/",
        contents=[f"+ {path}" for path in paths],
        plot_legend=rrb.PlotLegend(visible=legend),
        **kwargs,
    )


def _grid(views: list, columns: int | None = None, name: str | None = None):
    if columns is None:
        columns = 1 if len(views) <= 4 else 2
    return rrb.Grid(*views, grid_columns=columns, name=name)


def _scene_view(prefix: str, index: int, several: bool, frame: SceneFrame | None) -> rrb.View:
    base = root(prefix)
    if several:
        color = run_color(prefix, index)
        name = f"{run_label(prefix)} ({COLOR_NAMES.get(color, 'colour')})"
    else:
        name = "robot"
    eye = None
    if frame is not None:
        eye = rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=frame.eye.tolist(),
            look_target=frame.look_target.tolist(),
            eye_up=[0.0, 0.0, 1.0],
        )
    return rrb.Spatial3DView(
        name=name,
        origin=base or "/",
        contents=[f"+ {base}/{entity}/**" for entity in SCENE_ENTITIES],
        eye_controls=eye,
        line_grid=rrb.LineGrid3D(visible=False),
    )


def default_blueprint(
    runs: Sequence[str] = ("",), layout: RunLayout | None = None
) -> rrb.Blueprint:
    """The layout for one run ("" or a prefix) or a comparison (several prefixes).

    Args:
        runs: the runs' prefixes.
        layout: what the runs hold; None for a layout of the 3D view and the behaviors only.
    """
    runs = list(runs) or [""]
    layout = layout or RunLayout()
    roots = [root(prefix) for prefix in runs]
    several = len(runs) > 1

    def paths(*tail: str) -> list[str]:
        return [f"{base}/{'/'.join(tail)}" for base in roots]

    scenes = [
        _scene_view(prefix, index, several, layout.frame) for index, prefix in enumerate(runs)
    ]
    behaviors = [
        _series_view(behavior_title(meta), paths("behaviors", part(meta.name), "error"))
        for meta in layout.tasks
        if meta.priority >= 0
    ]
    if not behaviors:
        behaviors = [_series_view("behaviors", paths("behaviors", "**"), legend=True)]
    tabs = []
    if layout.levels:
        step = [
            path
            for priority in layout.levels
            for quantity in ("rank", "dropped")
            for path in paths("levels", part(str(priority)), quantity)
        ]
        sigma = [
            path
            for priority in layout.levels
            for path in paths("levels", part(str(priority)), "log10_min_singular_value")
        ]
        tabs.append(
            rrb.Horizontal(
                # A comparison's legends list every level twice and cover the curves.
                _series_view("rank, dropped directions", step, legend=not several),
                _series_view("log₁₀ σ_min", sigma, legend=not several),
                name="levels",
            )
        )
    if layout.supports:
        supports = [part(name) for name in layout.supports]
        tabs.append(
            rrb.Horizontal(
                _series_view(
                    "normal force [N]",
                    [p for name in supports for p in paths("supports", name, "normal_force")],
                    legend=True,
                ),
                _series_view(
                    "friction ratio (> 1 slips)",
                    [p for name in supports for p in paths("supports", name, "friction_ratio")],
                    legend=True,
                ),
                _series_view(
                    "sole displacement [mm]",
                    [
                        p
                        for meta in layout.tasks
                        if meta.priority < 0
                        for p in paths("behaviors", part(meta.name), "error")
                    ],
                    legend=True,
                ),
                name="supports",
            )
        )
    for quantity, title, unit, limits in (
        ("position", "angles", "rad", "position_limits"),
        ("velocity", "speeds", "rad/s", None),
        ("torque", "torques", "N m", "torque_limits"),
    ):
        views = []
        for label, joints in layout.limbs:
            entities = [p for joint in joints for p in paths("joints", part(joint), quantity)]
            if limits:
                entities += [p for joint in joints for p in paths("joints", part(joint), limits)]
            views.append(_series_view(f"{label} [{unit}]", entities, legend=True))
        if quantity == "torque":
            views.append(_series_view("saturated joints", paths("saturation")))
        if views:
            tabs.append(_grid(views, columns=2 if len(views) > 2 else 1, name=f"joint {title}"))
    # Joints reaching their limits, and a sequence's phases as they begin and end.
    events = [f"+ {p}" for p in paths("events/**") + paths("phases")]
    tabs.append(rrb.TextLogView(name="events", origin="/", contents=events))
    plots = rrb.Vertical(
        _grid(behaviors),
        rrb.Tabs(*tabs, active_tab=0),
        row_shares=[3, 2],
    )
    scene = scenes[0] if len(scenes) == 1 else rrb.Horizontal(*scenes)
    return rrb.Blueprint(
        rrb.Horizontal(scene, plots, column_shares=[2, 3]),
        collapse_panels=True,
    )
