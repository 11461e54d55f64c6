"""Recording simulated runs to Rerun: one ``.rrd`` file and/or a live viewer.

A `Recording` owns one `rerun.RecordingStream`; each run of a behavior (one controller) gets a
`RunRecorder` whose entities sit under ``/<prefix>/`` (nothing for a single run):

* ``world/<body>``: the body's world pose per step (``Transform3D``), and under it, logged once
  as static data, every visible MuJoCo geom of the body as a Rerun primitive
  (``world/<body>/<geom>``, with the geom's local pose as a static transform). The world body's
  geoms (floor, obstacles) are under ``world/world``; bodies welded to the world get a static pose.
* ``behaviors/<name>/error`` (norm of the error vector), ``potential``, ``reference/<i>``
  (reference components, for behaviors with a target and at most `MAX_REFERENCE_COMPONENTS`
  coordinates), and for position, pose and CoM behaviors
  ``target`` and ``current`` 3D points every `MARKER_EVERY` steps. A behavior not evaluated at a
  step (its schedule has not begun) is NaN there.
* ``torques/<joint>`` (commanded torque after saturation) and ``saturation`` (joints saturated).
* ``levels/<priority>/rank``, ``dropped``, ``min_singular_value``.
* ``contacts``: contact forces as arrows at the contact points every `CONTACT_EVERY` steps,
  scaled by `CONTACT_FORCE_SCALE` [m/N].
* ``support/polygon`` (floating base): the convex hull of the robot's contact points with the
  ground, and ``support/com``: the centre of mass projected on the ground, every
  `CONTACT_EVERY` steps.
* ``supports/<support>/normal_force`` [N], ``friction_ratio`` (‖f_t‖ / μ f_n, above 1 outside
  the cone) and ``pulling`` (1 while the normal force pulls on the floor): the contact wrench
  the controller expects at each support (floating base), every step.
* ``pushes``: external forces applied by the simulator (scheduled pushes) as arrows ending at
  their line of action, scaled by `PUSH_FORCE_SCALE` [m/N], every step while one acts.
* ``world/markers/<name>``: extra points from `RunRecorder.log_markers`.

Per-step data is only copied into preallocated numpy buffers; every ``flush_every`` steps (and at
`Recording.close`) the buffers are sent with ``send_columns`` on the ``sim_time`` timeline
(a duration in seconds). Wall-clock time is kept out of the file, so the same run gives the same
data. `Recording.close` is safe to call from a ``finally:`` block (also after Ctrl-C) and
leaves a file that passes ``rerun rrd verify``.
"""

from __future__ import annotations

import atexit
import importlib.metadata
import math
import uuid
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from wbcspec.controller import ControlOutput, PrioritizedController
from wbcspec.robot import Robot
from wbcspec.simulator import contact_forces

TIMELINE = "sim_time"
FLUSH_EVERY = 500
MARKER_EVERY = 20
CONTACT_EVERY = 10
CONTACT_FORCE_SCALE = 1e-3
"""Arrow length per newton of contact force [m/N]."""
PUSH_FORCE_SCALE = 2e-3
"""Arrow length per newton of push [m/N]."""
HULL_TOLERANCE = 1e-4
"""Support-polygon corners closer than this to the line of their neighbours are dropped [m]."""
PLANE_HALF_SIZE = 5.0
"""Half extent drawn for an infinite MuJoCo plane [m]."""
PLANE_THICKNESS = 0.002
VISIBLE_GEOM_GROUPS = 3
"""Geoms in groups 0-2 are drawn (MuJoCo's viewer default); higher groups are collision-only."""
MAX_REFERENCE_COMPONENTS = 6
"""Reference components are logged for behaviors of at most this dimension (not postures)."""
POINT_TYPES = frozenset({"position", "com", "pose"})
"""Behavior types whose first three coordinates are a point in the world."""
DEFAULT_VIEWER_PORT = 9876
FLUSH_TIMEOUT = 60.0
"""Longest wait [s] for the sinks at `Recording.close` (a live viewer may be gone)."""

_TARGET_COLOR = np.array([[255, 64, 64, 255]], dtype=np.uint8)
_CURRENT_COLOR = np.array([[64, 200, 255, 255]], dtype=np.uint8)
_CONTACT_COLOR = np.array([[255, 200, 0, 255]], dtype=np.uint8)
_MARKER_COLOR = np.array([[120, 255, 120, 255]], dtype=np.uint8)
_SUPPORT_COLOR = np.array([[80, 255, 160, 255]], dtype=np.uint8)
_PUSH_COLOR = np.array([[255, 60, 200, 255]], dtype=np.uint8)
_SOLID = rr.components.FillMode.Solid


@dataclass(frozen=True)
class TaskMeta:
    """What a recording needs to know about one behavior.

    Attributes:
        name: behavior name (the key of ``ControlOutput.evaluations``).
        type_name: the task's ``type_name`` ("position", "com", "posture", ...).
        unit: unit of its error.
        dim: number of task coordinates.
        priority: its level's priority (-1 for the supports of a floating base).
    """

    name: str
    type_name: str
    unit: str
    dim: int
    priority: int


def controller_metadata(controller: PrioritizedController) -> tuple[list[TaskMeta], list[int]]:
    """Behaviors and level priorities of a controller, in the order it evaluates them.

    Supports (floating base) are level -1.
    """
    levels = [(-1, controller.supports)] if controller.supports else []
    levels += [(level.priority, level.tasks) for level in controller.levels]
    tasks = [
        TaskMeta(task.name, task.type_name, task.unit, task.dim, priority)
        for priority, level_tasks in levels
        for task in level_tasks
    ]
    return tasks, [priority for priority, _ in levels]


def package_versions() -> dict[str, str]:
    """Versions of the packages a run depends on, as recording properties."""
    versions = {}
    for package in ("wbcspec", "mujoco", "pin", "rerun-sdk", "numpy"):
        try:
            versions[f"version.{package}"] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            continue
    return versions


def _root(prefix: str) -> str:
    """Entity path of a run's root: "" or "/<prefix>" (each "/"-separated part escaped)."""
    parts = [part for part in prefix.split("/") if part]
    return "".join(f"/{rr.escape_entity_path_part(part)}" for part in parts)


def _part(name: str) -> str:
    return rr.escape_entity_path_part(name)


def default_blueprint(runs: Sequence[str] = ("",)) -> rrb.Blueprint:
    """3D world on the left; behaviors, levels and torques as time series on the right.

    With several runs every view shows all of them (the views' origin is ``/``), selected by
    explicit per-run query expressions (Rerun has no single-segment wildcard).
    """
    roots = [_root(prefix) for prefix in runs] or [""]
    origin = (roots[0] or "/") if len(roots) == 1 else "/"

    def contents(*parts: str) -> list[str]:
        return [f"+ {root}/{part}/**" for root in roots for part in parts]

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                name="world",
                origin=origin,
                contents=contents("world", "contacts", "support", "pushes", "behaviors"),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="behaviors", origin=origin, contents=contents("behaviors")),
                rrb.TimeSeriesView(
                    name="levels and supports",
                    origin=origin,
                    contents=contents("levels", "supports"),
                ),
                rrb.TimeSeriesView(
                    name="torques", origin=origin, contents=contents("torques", "saturation")
                ),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


class Recording:
    """One .rrd file (and/or a live viewer) holding one or more runs of a behavior.

    Args:
        path: the .rrd file to write, or None for a live viewer only.
        application_id: Rerun application id (the viewer groups recordings by it).
        live: also stream to a viewer: spawns one, or connects to the one already listening on
            ``viewer_port``.
        properties: recording properties (behavior file text, its sha256, controller names, ...);
            package versions are added unless given. Sent as the recording property
            ``wbcspec`` and as a static markdown ``TextDocument`` at ``/properties``.
        blueprint_runs: prefixes of the runs the default blueprint shows ("" for a single run).
        recording_id: Rerun recording id; a random UUID when None.
        recording_name: name shown in the viewer; the application id when None.
        viewer_port: port of the live viewer.
    """

    def __init__(
        self,
        path: Path | str | None,
        *,
        application_id: str = "wbcspec",
        live: bool = False,
        properties: Mapping[str, str] | None = None,
        blueprint_runs: Sequence[str] = ("",),
        recording_id: str | None = None,
        recording_name: str | None = None,
        viewer_port: int = DEFAULT_VIEWER_PORT,
    ) -> None:
        if path is None and not live:
            raise ValueError("a Recording needs a path, live=True, or both")
        self.path = None if path is None else Path(path)
        self.recording_id = recording_id or str(uuid.uuid4())
        self.runs: list[RunRecorder] = []
        self._closed = False
        # send_properties=False: the automatic properties carry the wall-clock start time.
        self.stream = rr.RecordingStream(
            application_id, recording_id=self.recording_id, send_properties=False
        )
        self.stream.set_log_time_enabled(False)
        self.stream.set_log_tick_enabled(False)
        blueprint = default_blueprint(blueprint_runs)
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        if live:
            self._connect_live(viewer_port, blueprint)
        else:
            self.stream.save(self.path, default_blueprint=blueprint)
        atexit.register(self.close)
        self.stream.send_recording_name(recording_name or application_id)
        self.properties = {**package_versions(), **dict(properties or {})}
        self._send_properties(self.properties)

    def _connect_live(self, port: int, blueprint: rrb.Blueprint) -> None:
        sinks = [] if self.path is None else [rr.FileSink(str(self.path))]
        try:
            # Spawning is skipped when a viewer already listens on the port.
            rr.spawn(port=port, connect=False, recording=self.stream)
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
        except Exception as error:  # no viewer executable, no display, ...
            if self.path is None:
                raise
            message = f"no live Rerun viewer ({error}); recording to the file only"
            warnings.warn(message, stacklevel=3)
        self.stream.set_sinks(*sinks, default_blueprint=blueprint)

    def _send_properties(self, properties: Mapping[str, str]) -> None:
        if not properties:
            return
        try:
            self.stream.send_property("wbcspec", rr.AnyValues(**properties))
        except Exception as error:  # the TextDocument below carries them too
            warnings.warn(f"cannot send recording properties: {error}", stacklevel=3)
        lines = []
        for key, value in properties.items():
            if "\n" in value:
                lines += [f"## {key}", "", "```", value.rstrip("\n"), "```", ""]
            else:
                lines.append(f"- **{key}**: `{value}`")
        self.stream.log(
            "/properties",
            rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )

    def run(
        self,
        prefix: str,
        robot: Robot,
        evaluations_meta: Sequence[TaskMeta],
        levels_meta: Sequence[int],
        *,
        flush_every: int = FLUSH_EVERY,
    ) -> RunRecorder:
        """Start recording one run under ``/<prefix>/`` (everything at the root for "").

        Logs the robot's and the world's geometry (static) at once.
        """
        if self._closed:
            raise RuntimeError("the recording is closed")
        if any(run.prefix.strip("/") == prefix.strip("/") for run in self.runs):
            raise ValueError(f"a run with prefix '{prefix}' is already recorded")
        recorder = RunRecorder(
            self.stream, prefix, robot, evaluations_meta, levels_meta, flush_every=flush_every
        )
        self.runs.append(recorder)
        return recorder

    def close(self) -> None:
        """Send every buffered step, then flush and close the file and viewer connections.

        Idempotent; safe in a ``finally:`` block.
        """
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        try:
            for recorder in self.runs:
                recorder.flush()
        finally:
            try:
                self.stream.flush(timeout_sec=FLUSH_TIMEOUT)
            except Exception as error:  # a live viewer that went away must not lose the file
                warnings.warn(f"Rerun flush did not complete: {error}", stacklevel=2)
            finally:
                # Closes the file with its footer (and the viewer connection).
                self.stream.disconnect()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


@dataclass
class _Arrows:
    """Arrows sampled at some ticks (contact forces, pushes), until they are sent as columns.

    Attributes:
        shown: the last sample had arrows, so the next must be taken too, to clear them.
    """

    times: list[float] = field(default_factory=list)
    origins: list[np.ndarray] = field(default_factory=list)
    vectors: list[np.ndarray] = field(default_factory=list)
    shown: bool = False

    def append(self, time: float, origins: np.ndarray, vectors: np.ndarray) -> None:
        self.times.append(time)
        self.origins.append(origins)
        self.vectors.append(vectors)
        self.shown = len(origins) > 0

    def clear(self) -> None:
        self.times, self.origins, self.vectors = [], [], []


@dataclass
class _TaskSlot:
    meta: TaskMeta
    start: int
    stop: int
    keep_reference: bool = True
    has_reference: bool = False
    reference_styled: bool = False


class RunRecorder:
    """Buffers one run's per-step data and sends it in columns.

    Call `log_step` once per control tick, with the MuJoCo data and the controller output of the
    same instant (after computing the torque, before stepping the simulator).

    Args:
        stream: the recording stream.
        prefix: entity prefix of the run ("" for none).
        robot: the simulated robot.
        evaluations_meta: the behaviors to record.
        levels_meta: priorities of the levels to record.
        flush_every: steps buffered between two sends.
    """

    def __init__(
        self,
        stream: rr.RecordingStream,
        prefix: str,
        robot: Robot,
        evaluations_meta: Sequence[TaskMeta],
        levels_meta: Sequence[int],
        *,
        flush_every: int = FLUSH_EVERY,
    ) -> None:
        if flush_every < 1:
            raise ValueError("flush_every must be positive")
        self.stream = stream
        self.prefix = prefix
        self.root = _root(prefix)
        self.robot = robot
        self.model = robot.mj_model
        self._label = f"{prefix}: " if prefix else ""
        self._capacity = flush_every
        m = self.model
        self._body_paths = [f"{self.root}/world/{_part(name)}" for name in _body_names(m)]
        self._moving_bodies = [
            body
            for body in range(1, m.nbody)
            if m.body_weldid[body] != 0 or m.body_mocapid[body] >= 0
        ]
        self._joints = [
            (joint.name, joint.v_index) for joint in robot.joints if joint.torque_limit > 0.0
        ]
        self._joint_columns = np.array([v for _, v in self._joints], dtype=int)
        self.tasks: list[_TaskSlot] = []
        offset = 0
        for meta in evaluations_meta:
            keep = meta.dim <= MAX_REFERENCE_COMPONENTS
            self.tasks.append(_TaskSlot(meta, offset, offset + meta.dim, keep_reference=keep))
            offset += meta.dim
        self._task_rows = [
            (slot.meta.name, slot.start, slot.stop, k, slot.keep_reference)
            for k, slot in enumerate(self.tasks)
        ]
        self.levels = list(levels_meta)
        self._level_index = {priority: j for j, priority in enumerate(self.levels)}

        capacity = self._capacity
        self._count = 0
        self._step = 0
        self._times = np.zeros(capacity)
        self._xpos = np.zeros((capacity, m.nbody, 3))
        self._xquat = np.zeros((capacity, m.nbody, 4))
        self._torque = np.zeros((capacity, robot.nv))
        self._saturated = np.zeros((capacity, robot.nv), dtype=bool)
        self._error = np.full((capacity, offset), np.nan)
        self._reference = np.full((capacity, offset), np.nan)
        self._potential = np.full((capacity, len(self.tasks)), np.nan)
        self._level_values = np.full((capacity, len(self.levels), 3), np.nan)
        # The controller's expected support wrenches: per support its normal force [N], friction
        # cone ratio and whether it pulls on the floor; allocated at the first floating tick.
        self._support_names: tuple[str, ...] = ()
        self._support_values: np.ndarray | None = None
        self._contacts = _Arrows()
        self._markers: dict[str, tuple[list[float], list[np.ndarray]]] = {}
        # Support polygon and CoM projection (floating base), sampled with the contacts.
        self._floating = robot.floating
        self._static_geoms = robot.static_geoms
        self._support_times: list[float] = []
        self._support_polygons: list[np.ndarray] = []
        self._com_points: list[np.ndarray] = []
        self._ground_height = 0.0
        # Pushes: sampled every step while one acts, then cleared once.
        self._pushes = _Arrows()
        self._styled_markers: set[str] = set()

        self._log_static()

    # --- static data ------------------------------------------------------------------------

    def _log_static(self) -> None:
        m = self.model
        log = self.stream.log
        log(f"{self.root}/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        # Bodies welded to the world never move: one static pose (independent of qpos).
        data = mujoco.MjData(m)
        mujoco.mj_kinematics(m, data)
        moving = set(self._moving_bodies)
        for body in range(1, m.nbody):
            if body not in moving:
                log(
                    self._body_paths[body],
                    rr.Transform3D(translation=data.xpos[body], quaternion=_xyzw(data.xquat[body])),
                    static=True,
                )
        for geom in range(m.ngeom):
            shape = _geom_shape(m, geom)
            if shape is None:
                continue
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom{geom}"
            path = f"{self._body_paths[int(m.geom_bodyid[geom])]}/{_part(name)}"
            pose = rr.Transform3D(translation=m.geom_pos[geom], quaternion=_xyzw(m.geom_quat[geom]))
            log(path, pose, shape, static=True)
        # Styles, once: a name per series, a colour and size per marker entity.
        root, label = self.root, self._label

        def series(path: str, name: str, visible: bool = True) -> None:
            style = rr.SeriesLines(names=f"{label}{name}", visible_series=[visible])
            log(path, style, static=True)

        def markers(path: str, archetype, color, radius: float) -> None:
            log(path, archetype.from_fields(colors=color, radii=radius), static=True)

        for slot in self.tasks:
            meta = slot.meta
            base = f"{root}/behaviors/{_part(meta.name)}"
            unit = f" [{meta.unit}]" if meta.unit else ""
            series(f"{base}/error", f"{meta.name} |e|{unit}")
            series(f"{base}/potential", f"{meta.name} U", visible=False)
            if meta.type_name in POINT_TYPES and meta.dim >= 3:
                markers(f"{base}/target", rr.Points3D, _TARGET_COLOR, 0.015)
                markers(f"{base}/current", rr.Points3D, _CURRENT_COLOR, 0.012)
        for joint, _ in self._joints:
            series(f"{root}/torques/{_part(joint)}", joint)
        series(f"{root}/saturation", "saturated joints")
        for priority in self.levels:
            for quantity in ("rank", "dropped", "min_singular_value"):
                series(
                    f"{root}/levels/{_part(str(priority))}/{quantity}",
                    f"level {priority} {quantity}",
                )
        markers(f"{root}/contacts", rr.Arrows3D, _CONTACT_COLOR, 0.004)
        markers(f"{root}/pushes", rr.Arrows3D, _PUSH_COLOR, 0.012)
        if self._floating:
            markers(f"{root}/support/polygon", rr.LineStrips3D, _SUPPORT_COLOR, 0.004)
            markers(f"{root}/support/com", rr.Points3D, _SUPPORT_COLOR, 0.02)

    # --- per step ---------------------------------------------------------------------------

    def log_step(self, time: float, data: mujoco.MjData, output: ControlOutput) -> None:
        """Buffer one control tick (no Rerun call, except a send every ``flush_every`` steps)."""
        i = self._count
        self._times[i] = time
        self._xpos[i] = data.xpos
        self._xquat[i] = data.xquat
        self._torque[i] = output.torque
        self._saturated[i] = output.saturated
        evaluations = output.evaluations
        error, reference, potential = self._error[i], self._reference[i], self._potential[i]
        for name, start, stop, k, keep_reference in self._task_rows:
            evaluation = evaluations.get(name)
            if evaluation is None:
                continue
            error[start:stop] = evaluation.error
            potential[k] = evaluation.potential
            if keep_reference and evaluation.reference is not None:
                reference[start:stop] = evaluation.reference
        values = self._level_values[i]
        index = self._level_index
        for level in output.levels:
            j = index.get(level.priority)
            if j is not None:
                values[j] = (level.rank, level.dropped, level.min_singular_value)
        supports = output.supports
        if supports is not None:
            if self._support_values is None:
                self._support_names = tuple(
                    name.removeprefix("support/") for name in supports.names
                )
                shape = (self._capacity, len(self._support_names), 3)
                self._support_values = np.full(shape, np.nan)
            row = self._support_values[i]
            row[:, 0] = supports.wrenches[:, 2]
            row[:, 1] = supports.friction_ratio
            row[:, 2] = supports.unilateral_violation
        if self._step % CONTACT_EVERY == 0:
            if data.ncon or self._contacts.shown:
                self._sample_contacts(time, data)
            if self._floating:
                self._sample_support(time, data)
        if self._pushes.shown or data.xfrc_applied.any():
            self._sample_pushes(time, data)
        self._step += 1
        self._count = i + 1
        if self._count >= self._capacity:
            self.flush()

    def _sample_contacts(self, time: float, data: mujoco.MjData) -> None:
        origins, forces = contact_forces(self.model, data)
        self._contacts.append(time, origins, forces * CONTACT_FORCE_SCALE)

    def _sample_support(self, time: float, data: mujoco.MjData) -> None:
        """Support polygon: hull of the ground contacts; CoM: its projection on the ground."""
        count = data.ncon
        polygon = np.zeros((0, 3))
        if count:
            first = data.contact.geom1[:count]
            second = data.contact.geom2[:count]
            on_ground = self._static_geoms[first] != self._static_geoms[second]
            points = np.array(data.contact.pos[:count], dtype=float).reshape(count, 3)[on_ground]
            if len(points):
                self._ground_height = float(points[:, 2].mean())
                hull = convex_hull_2d(points[:, :2])
                polygon = np.column_stack((hull, np.full(len(hull), self._ground_height)))
                # Closed strip.
                polygon = np.vstack((polygon, polygon[:1]))
        com = np.array(data.subtree_com[0], dtype=float)
        com[2] = self._ground_height
        self._support_times.append(time)
        self._support_polygons.append(polygon)
        self._com_points.append(com[None])

    def _sample_pushes(self, time: float, data: mujoco.MjData) -> None:
        """Arrows for the external forces on bodies, ending at their lines of action."""
        forces = data.xfrc_applied[:, :3]
        pushed = np.flatnonzero(np.any(forces != 0.0, axis=1))
        force = np.array(forces[pushed], dtype=float)
        torque = np.array(data.xfrc_applied[pushed, 3:], dtype=float)
        # The point of the line of action nearest the centre of mass: c + f x t / |f|^2.
        nearest = np.cross(force, torque) / np.sum(force * force, axis=1, keepdims=True)
        point = np.array(data.xipos[pushed], dtype=float) + nearest
        vectors = force * PUSH_FORCE_SCALE
        self._pushes.append(time, point - vectors, vectors)

    def log_markers(self, time: float, name: str, points: np.ndarray) -> None:
        """Buffer extra world points (support polygon, CoM projection, ...) at ``world/markers``."""
        times, batches = self._markers.setdefault(name, ([], []))
        times.append(time)
        batches.append(np.array(points, dtype=float).reshape(-1, 3))

    # --- sending ----------------------------------------------------------------------------

    def flush(self) -> None:
        """Send the buffered steps as columns on the ``sim_time`` timeline."""
        n = self._count
        if n:
            self._send_steps(n)
            self._error[:n] = np.nan
            self._reference[:n] = np.nan
            self._potential[:n] = np.nan
            self._level_values[:n] = np.nan
            if self._support_values is not None:
                self._support_values[:n] = np.nan
            self._count = 0
        for name, arrows in (("contacts", self._contacts), ("pushes", self._pushes)):
            if not arrows.times:
                continue
            origins = np.concatenate(arrows.origins)
            self._send_batches(
                f"{self.root}/{name}",
                arrows.times,
                arrows.vectors,
                lambda vectors, lengths, origins=origins: rr.Arrows3D.columns(
                    vectors=vectors, origins=origins
                ).partition(lengths),
            )
            arrows.clear()
        if self._support_times:
            self._send_support()
        for name, (times, batches) in self._markers.items():
            if not times:
                continue
            path = f"{self.root}/world/markers/{_part(name)}"
            if name not in self._styled_markers:
                self._styled_markers.add(name)
                self.stream.log(
                    path, rr.Points3D.from_fields(colors=_MARKER_COLOR, radii=0.01), static=True
                )
            self._send_batches(
                path,
                times,
                batches,
                lambda points, lengths: rr.Points3D.columns(positions=points).partition(lengths),
            )
        self._markers = {}

    def _send_support(self) -> None:
        times = self._support_times
        index = [rr.TimeColumn(TIMELINE, duration=np.asarray(times))]
        strips = [polygon for polygon in self._support_polygons if len(polygon)]
        lengths = np.array([1 if len(polygon) else 0 for polygon in self._support_polygons])
        self.stream.send_columns(
            f"{self.root}/support/polygon",
            indexes=index,
            columns=rr.LineStrips3D.columns(strips=strips).partition(lengths),
        )
        self.stream.send_columns(
            f"{self.root}/support/com",
            indexes=index,
            columns=rr.Points3D.columns(positions=np.concatenate(self._com_points)).partition(
                np.ones(len(times), dtype=np.int64)
            ),
        )
        self._support_times, self._support_polygons, self._com_points = [], [], []

    def _send_batches(self, path: str, times: list[float], batches: list[np.ndarray], columns):
        lengths = np.array([len(batch) for batch in batches], dtype=np.int64)
        stacked = np.concatenate(batches) if lengths.sum() else np.zeros((0, 3))
        self.stream.send_columns(
            path,
            indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(times))],
            columns=columns(stacked, lengths),
        )

    def _send_steps(self, n: int) -> None:
        send = self.stream.send_columns
        root = self.root
        times = self._times[:n].copy()
        index = [rr.TimeColumn(TIMELINE, duration=times)]

        # One scalar per row. Building the column from a ScalarBatch with shared offsets costs a
        # few µs against ~17 µs for rr.Scalars.columns, and a flush sends about a hundred.
        offsets = np.arange(n + 1, dtype=np.int32)
        descriptor = rr.Scalars.descriptor_scalars()
        translation_descriptor = rr.Transform3D.descriptor_translation()
        quaternion_descriptor = rr.Transform3D.descriptor_quaternion()

        def scalars(path: str, values: np.ndarray) -> None:
            batch = rr.components.ScalarBatch(np.ascontiguousarray(values, dtype=np.float64))
            send(
                path,
                indexes=index,
                columns=[rr.ComponentColumn(descriptor, batch, offsets=offsets)],
            )

        xpos, xquat = self._xpos[:n], self._xquat[:n]
        for body in self._moving_bodies:
            # Same arrays as rr.Transform3D.columns(translation=, quaternion=), 3x cheaper.
            translation = rr.components.Translation3DBatch(np.ascontiguousarray(xpos[:, body]))
            quaternion = rr.components.RotationQuatBatch(xquat[:, body][:, [1, 2, 3, 0]])
            send(
                self._body_paths[body],
                indexes=index,
                columns=[
                    rr.ComponentColumn(translation_descriptor, translation, offsets=offsets),
                    rr.ComponentColumn(quaternion_descriptor, quaternion, offsets=offsets),
                ],
            )

        error, reference = self._error[:n], self._reference[:n]
        # The buffer holds the steps that end at the current one.
        first_step = self._step - n
        marker_rows = np.flatnonzero((first_step + np.arange(n)) % MARKER_EVERY == 0)
        for k, slot in enumerate(self.tasks):
            meta = slot.meta
            base = f"{root}/behaviors/{_part(meta.name)}"
            task_error = error[:, slot.start : slot.stop]
            scalars(f"{base}/error", np.sqrt((task_error * task_error).sum(axis=1)))
            scalars(f"{base}/potential", self._potential[:n, k])
            task_reference = reference[:, slot.start : slot.stop]
            if not slot.has_reference and slot.keep_reference:
                slot.has_reference = bool(np.isfinite(task_reference).any())
            if slot.has_reference:
                for axis in range(meta.dim):
                    path = f"{base}/reference/{axis}"
                    if not slot.reference_styled:
                        self.stream.log(
                            path,
                            rr.SeriesLines(
                                names=f"{self._label}{meta.name} ref[{axis}]",
                                visible_series=[False],
                            ),
                            static=True,
                        )
                    scalars(path, task_reference[:, axis])
                slot.reference_styled = True
                if meta.type_name in POINT_TYPES and meta.dim >= 3 and len(marker_rows):
                    target = task_reference[marker_rows, :3]
                    current = target - task_error[marker_rows, :3]
                    active = np.isfinite(current).all(axis=1)
                    lengths = active.astype(np.int64)
                    marker_index = [rr.TimeColumn(TIMELINE, duration=times[marker_rows])]
                    for name, points in (("target", target), ("current", current)):
                        send(
                            f"{base}/{name}",
                            indexes=marker_index,
                            columns=rr.Points3D.columns(positions=points[active]).partition(
                                lengths
                            ),
                        )

        torque = self._torque[:n]
        for (joint, _), column in zip(self._joints, self._joint_columns, strict=True):
            scalars(f"{root}/torques/{_part(joint)}", torque[:, column])
        scalars(f"{root}/saturation", self._saturated[:n].sum(axis=1).astype(float))

        values = self._level_values[:n]
        for j, priority in enumerate(self.levels):
            base = f"{root}/levels/{_part(str(priority))}"
            for q, quantity in enumerate(("rank", "dropped", "min_singular_value")):
                scalars(f"{base}/{quantity}", values[:, j, q])

        if self._support_values is not None:
            supports = self._support_values[:n]
            for j, name in enumerate(self._support_names):
                base = f"{root}/supports/{_part(name)}"
                for q, quantity in enumerate(("normal_force", "friction_ratio", "pulling")):
                    scalars(f"{base}/{quantity}", supports[:, j, q])


# --- geometry -------------------------------------------------------------------------------


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of 2D points, counter-clockwise (Andrew's monotone chain).

    Repeated points and points within `HULL_TOLERANCE` of an edge are dropped; fewer than three
    distinct points come back as they are (a point or a segment).
    """
    # Sorted distinct points as tuples: for the few contacts of a tick, a fraction of the cost of
    # np.unique(axis=0), and what the chains below index.
    unique = sorted(set(map(tuple, np.asarray(points, dtype=float).reshape(-1, 2).tolist())))
    if len(unique) < 3:
        return np.array(unique, dtype=float).reshape(-1, 2)

    def keeps(o, corner, point) -> bool:
        # (corner − o) x (point − o) is the corner's distance to the right of o → point (outside
        # a counter-clockwise hull) times |point − o|: it stays if it sticks out that far.
        cross = (corner[0] - o[0]) * (point[1] - o[1]) - (corner[1] - o[1]) * (point[0] - o[0])
        return cross > HULL_TOLERANCE * math.hypot(point[0] - o[0], point[1] - o[1])

    def chain(ordered) -> list:
        hull: list = []
        for point in ordered:
            while len(hull) >= 2 and not keeps(hull[-2], hull[-1], point):
                hull.pop()
            hull.append(point)
        return hull

    lower = chain(unique)
    upper = chain(unique[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _xyzw(quat_wxyz: Iterable[float]) -> np.ndarray:
    w, x, y, z = quat_wxyz
    return np.array([x, y, z, w], dtype=float)


def _body_names(m: mujoco.MjModel) -> list[str]:
    return [
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body) or f"body{body}"
        for body in range(m.nbody)
    ]


_DEFAULT_GEOM_RGBA = np.array([0.5, 0.5, 0.5, 1.0])


def _geom_color(m: mujoco.MjModel, geom: int) -> np.ndarray:
    """The geom's colour: its rgba, or its material's (times the texture's mean colour)."""
    rgba = np.array(m.geom_rgba[geom], dtype=float)
    material = int(m.geom_matid[geom])
    if material >= 0 and np.allclose(rgba, _DEFAULT_GEOM_RGBA):
        rgba = np.array(m.mat_rgba[material], dtype=float)
        textures = [int(t) for t in np.atleast_1d(m.mat_texid[material]) if t >= 0]
        if textures:
            rgba[:3] *= _texture_mean(m, textures[0])
    return rgba


def _texture_mean(m: mujoco.MjModel, texture: int) -> np.ndarray:
    start = int(m.tex_adr[texture])
    channels = int(m.tex_nchannel[texture])
    size = int(m.tex_width[texture]) * int(m.tex_height[texture]) * channels
    pixels = np.asarray(m.tex_data[start : start + size], dtype=float).reshape(-1, channels)
    if channels < 3 or not len(pixels):
        return np.ones(3)
    return pixels[:, :3].mean(axis=0) / 255.0


def _geom_shape(m: mujoco.MjModel, geom: int):
    """The geom as a Rerun archetype in its own frame, or None when it is not drawn."""
    if int(m.geom_group[geom]) >= VISIBLE_GEOM_GROUPS:
        return None
    rgba = _geom_color(m, geom)
    if rgba[3] <= 0.0:
        return None
    color = np.round(np.clip(rgba, 0.0, 1.0) * 255).astype(np.uint8)[None]
    size = np.array(m.geom_size[geom], dtype=float)
    kind = int(m.geom_type[geom])
    types = mujoco.mjtGeom
    if kind == types.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=color, fill_mode=_SOLID)
    if kind == types.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=color, fill_mode=_SOLID)
    if kind == types.mjGEOM_CAPSULE:
        # Rerun capsules run from z = 0 to z = length; MuJoCo's are centred on the origin.
        return rr.Capsules3D(
            lengths=[2.0 * size[1]],
            radii=[size[0]],
            translations=[[0.0, 0.0, -size[1]]],
            colors=color,
            fill_mode=_SOLID,
        )
    if kind == types.mjGEOM_CYLINDER:
        return rr.Cylinders3D(
            lengths=[2.0 * size[1]],
            radii=[size[0]],
            centers=[[0.0, 0.0, 0.0]],
            colors=color,
            fill_mode=_SOLID,
        )
    if kind == types.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=color, fill_mode=_SOLID)
    if kind == types.mjGEOM_PLANE:
        half_x = size[0] if size[0] > 0 else PLANE_HALF_SIZE
        half_y = size[1] if size[1] > 0 else PLANE_HALF_SIZE
        half_z = 0.5 * PLANE_THICKNESS
        return rr.Boxes3D(
            half_sizes=[[half_x, half_y, half_z]],
            centers=[[0.0, 0.0, -half_z]],
            colors=color,
            fill_mode=_SOLID,
        )
    if kind == types.mjGEOM_MESH:
        mesh = int(m.geom_dataid[geom])
        if mesh < 0:
            return None
        vertices = m.mesh_vert[m.mesh_vertadr[mesh] : m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
        faces = m.mesh_face[m.mesh_faceadr[mesh] : m.mesh_faceadr[mesh] + m.mesh_facenum[mesh]]
        return rr.Mesh3D(
            vertex_positions=np.array(vertices),
            triangle_indices=np.array(faces),
            albedo_factor=color[0],
        )
    return None  # heightfields, SDFs: not drawn
