"""One run's per-tick data: copied into buffers each tick, sent to Rerun as columns.

A `RunRecorder`'s entities sit under ``/<prefix>/`` (nothing for a single run):

* ``world/<body>``: the body's world pose per step (``Transform3D``), and under it, logged once
  as static data, every visible MuJoCo geom of the body as a Rerun primitive
  (``world/<body>/<geom>``, with the geom's local pose as a static transform). The world body's
  geoms (floor, obstacles) are under ``world/world``; bodies welded to the world get a static pose.
  The floor is drawn translucent and sized to the scene; in a comparison the robot's geoms are
  tinted with the run's colour.
* ``behaviors/<name>`` (static: type, unit, priority), ``behaviors/<name>/error`` (norm of the
  error vector in the unit the CLI shows: mm for lengths), ``potential``, ``reference/<i>``
  (reference components, hidden, for behaviors with a target and at most
  `MAX_REFERENCE_COMPONENTS` coordinates). A behavior not evaluated at a step (its schedule has
  not begun) is NaN there. A support ``support/left_foot`` is ``behaviors/support/left_foot``.
* ``scene/targets/<name>`` (position, pose and CoM behaviors, every `MARKER_EVERY` steps): a
  crosshair at the target and a line from it to the current point (``…/current``);
  ``scene/paths/<name>`` and ``scene/waypoints/<name>`` (static, at the end): the reference
  path as a line strip and a minimum-jerk target's waypoints; ``scene/zones/<name>/<obstacle>``
  (static): an obstacle behavior's zone, the obstacle grown by its threshold, as a wireframe.
* ``joints/<joint>/position`` [rad], ``velocity`` [rad/s], ``torque`` [N m] (commanded, after
  saturation), ``position_limits`` and ``torque_limits`` (lower and upper, as two lines over
  the run); ``saturation`` (joints saturated) and ``events``: a text entry when a joint reaches a
  limit (within `LIMIT_TOLERANCE`).
* ``levels/<priority>/rank``, ``dropped``, ``min_singular_value``, ``log10_min_singular_value``.
* ``contacts``: contact forces as arrows at the contact points every `CONTACT_EVERY` steps,
  scaled by `CONTACT_FORCE_SCALE` [m/N].
* ``support/polygon`` (floating base): the convex hull of the robot's contact points with the
  ground, ``support/com``: the centre of mass projected on the ground, and
  ``support/capture_point``: ξ = c + ċ / ω₀ on the ground (ω₀ = √(g / h), h the CoM's height
  above it) [m], every `CONTACT_EVERY` steps; ``support/wrenches``: the contact force the
  controller expects at each support, an arrow at the support's frame (`CONTACT_FORCE_SCALE`),
  every `MARKER_EVERY` steps.
* ``supports/<support>/normal_force`` [N], ``friction_ratio`` (‖f_t‖ / μ f_n, above 1 outside
  the cone) and ``pulling`` (1 while the normal force pulls on the floor): the contact wrench
  the controller expects at each support (floating base), every step; with ``bound_active`` (1
  while one of the support's bounds shaped its wrench, `wbcspec.supports`),
  ``centre_of_pressure_x``/``_y`` [m, world] and the wrench's other components ``force_x``,
  ``force_y`` [N], ``moment_x``, ``moment_y``, ``moment_z`` [N m] (world axes, at the frame).
* ``pushes``: external forces applied by the simulator (scheduled pushes) as arrows along their
  line of action, ending where it meets the robot's surface (outside the body), scaled by
  `PUSH_FORCE_SCALE` [m/N], every step while one acts.
* ``world/markers/<name>``: extra points from `RunRecorder.log_markers`.

Per-step data is only copied into the preallocated numpy buffers of a `TickBuffers`
(`wbcspec.recording.buffers`); every ``flush_every`` steps (and at the end) the buffers are sent
with ``send_columns`` on the ``sim_time`` timeline (a duration in seconds). To record more per
tick: a buffer and its copy in `TickBuffers`, a send in `_send_steps` and its style in
`_log_static` (and a path in the blueprint's view).

(About 680 lines, kept in one class: each entity's style, logged once in `_log_static`, and its
columns, sent in `_send_steps`, are the two halves of one entity list, side by side so that a
recorded quantity is added in one place; the buffers and the scene geometry are elsewhere.)
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import mujoco
import numpy as np
import rerun as rr

from wbcspec.controller import ControlOutput
from wbcspec.joint_limits import limit_side
from wbcspec.recording.blueprint import RunLayout
from wbcspec.recording.buffers import (
    CONTACT_FORCE_SCALE,
    SUPPORT_QUANTITIES,
    TaskSlot,
    TickBuffers,
)
from wbcspec.recording.meta import TaskMeta, limb_groups
from wbcspec.recording.paths import part, root
from wbcspec.recording.scene import (
    VIEW_ASPECT,
    body_names,
    log_scene,
    scene_frame,
)
from wbcspec.robot import Robot
from wbcspec.tasks import behavior_types
from wbcspec.units import display_scale, display_unit

TIMELINE = "sim_time"
FLUSH_EVERY = 10_000
"""Ticks buffered between two sends to a file (10 s at 1 kHz; 23-30 MB of buffers for the
shipped files): a send costs about 0.2 ms per entity, 35-55 ms for the shipped files' 185-230
entities, so fewer, longer columns keep the recorder's share of a tick small; a run of up to
this many ticks sends once, after its loop."""
LIVE_FLUSH_EVERY = 250
"""Ticks buffered between two sends to a live viewer, which shows them as they come."""
MARKER_EVERY = 20
MAX_REFERENCE_COMPONENTS = 6
"""Reference components are logged for behaviors of at most this dimension (not postures)."""
POINT_TYPES = frozenset(name for name, kind in behavior_types().items() if kind.draws_target)
"""Behavior types whose first three coordinates are a point in the world (`draws_target`)."""
CROSSHAIR_HALF = 0.1
"""Half length of a target's crosshair arms [m]: they stick out of the hand they mark."""
PATH_MOVES = 1e-3
"""A reference that moves more than this is drawn as a path [m]."""
LEVEL_QUANTITIES = ("rank", "dropped", "min_singular_value", "log10_min_singular_value")

_TARGET_COLOR = np.array([255, 40, 40, 255], dtype=np.uint8)
_CURRENT_COLOR = np.array([[255, 230, 40, 255]], dtype=np.uint8)
_PATH_COLOR = np.array([[255, 255, 255, 200]], dtype=np.uint8)
_CONTACT_COLOR = np.array([[255, 200, 0, 255]], dtype=np.uint8)
_MARKER_COLOR = np.array([[120, 255, 120, 255]], dtype=np.uint8)
_SUPPORT_COLOR = np.array([[80, 255, 160, 255]], dtype=np.uint8)
_CAPTURE_COLOR = np.array([[255, 120, 255, 255]], dtype=np.uint8)
_PUSH_COLOR = np.array([[255, 60, 200, 255]], dtype=np.uint8)
_WRENCH_COLOR = np.array([[60, 220, 255, 255]], dtype=np.uint8)
_LIMIT_COLOR = [150, 150, 150, 255]
_SCALARS = rr.Scalars.descriptor_scalars()


class RunRecorder:
    """Buffers one run's per-step data and sends it in columns.

    Call `log_step` once per control tick, with the MuJoCo data and the controller output of the
    same instant (after computing the torque, before stepping the simulator), and `finish` at the
    end (`Recording.close` does).

    Args:
        stream: the recording stream.
        prefix: entity prefix of the run ("" for none).
        robot: the simulated robot.
        evaluations_meta: the behaviors to record.
        levels_meta: priorities of the levels to record.
        flush_every: steps buffered between two sends.
        color: the run's colour (RGB) in a comparison: every series and the robot's geoms get
            it; None keeps the viewer's and MuJoCo's colours.
        label: the run's name in legends ("" for a single run: the series' own names).
        pushes: (body, point in the body's frame [m]) of the pushes the run applies, so that
            their arrows end at their point of application.
        controller: the run's controller, recorded at ``run`` (with the label) for readers.
        view_aspect: width over height of the run's 3D view, for the camera's distance.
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
        color: tuple[int, int, int] | None = None,
        label: str = "",
        pushes: Sequence[tuple[str, np.ndarray]] = (),
        controller: str = "",
        view_aspect: float = VIEW_ASPECT,
    ) -> None:
        if flush_every < 1:
            raise ValueError("flush_every must be positive")
        self.stream = stream
        self.prefix = prefix
        self.root = root(prefix)
        self.robot = robot
        self.model = robot.mj_model
        self.color = color
        self.label = label
        self.controller = controller
        self._capacity = flush_every
        m = self.model
        self._body_paths = [f"{self.root}/world/{part(name)}" for name in body_names(m)]
        self._moving_bodies = [
            body
            for body in range(1, m.nbody)
            if m.body_weldid[body] != 0 or m.body_mocapid[body] >= 0
        ]
        # Every 1-DOF joint: its MuJoCo qpos and dof addresses, its limits and torque limit.
        self._joints = list(robot.joints)
        self._qpos_index = np.array(
            [
                m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j.name)]
                for j in self._joints
            ],
            dtype=int,
        )
        self._dof_index = np.array([joint.v_index for joint in self._joints], dtype=int)
        self._lower = np.array([joint.lower for joint in self._joints], dtype=float)
        self._upper = np.array([joint.upper for joint in self._joints], dtype=float)
        self._at_limit = np.zeros(len(self._joints), dtype=bool)
        self.limit_events: list[tuple[float, str, str, float]] = []
        """(time [s], joint, "lower" or "upper", limit) each time a joint reaches a limit."""
        self._limits_first_time: float | None = None
        self._last_time: float | None = None
        self.tasks: list[TaskSlot] = []
        offset = 0
        for meta in evaluations_meta:
            keep = meta.dim <= MAX_REFERENCE_COMPONENTS
            self.tasks.append(TaskSlot(meta, offset, offset + meta.dim, keep_reference=keep))
            offset += meta.dim
        self.levels = list(levels_meta)
        self._push_points = {
            robot.mj_body_id(body): np.asarray(point, dtype=float) for body, point in pushes
        }

        self.buffers = TickBuffers(
            robot,
            [
                (slot.meta.name, slot.start, slot.stop, k, slot.keep_reference)
                for k, slot in enumerate(self.tasks)
            ],
            self.levels,
            self._capacity,
            self._push_points,
        )
        self._markers: dict[str, tuple[list[float], list[np.ndarray]]] = {}
        self._styled_markers: set[str] = set()
        self._finished = False

        data = mujoco.MjData(m)
        mujoco.mj_kinematics(m, data)
        self.frame = scene_frame(m, data, view_aspect)
        self._log_static(data)

    @property
    def layout(self) -> RunLayout:
        """What the default blueprint shows of this run."""
        supports = tuple(
            meta.name.removeprefix("support/") for meta in self.tasks_meta if meta.priority < 0
        )
        return RunLayout(
            tasks=self.tasks_meta,
            levels=self.levels,
            limbs=limb_groups(self.robot),
            supports=supports,
            frame=self.frame,
        )

    @property
    def tasks_meta(self) -> list[TaskMeta]:
        return [slot.meta for slot in self.tasks]

    # --- static data ------------------------------------------------------------------------

    def _log_static(self, data: mujoco.MjData) -> None:
        m = self.model
        log = self.stream.log
        for path in {self.root or "/", f"{self.root}/world"}:
            log(path, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        log_scene(
            self.stream,
            self.root,
            m,
            data,
            self._body_paths,
            self._moving_bodies,
            self.frame,
            self.color,
            self.tasks_meta,
        )
        # Styles, once: a name and colour per series, a colour and size per marker entity.
        root, label = self.root, self.label
        colors = None if self.color is None else [[*self.color, 255]]

        def series(path: str, name: str, visible: bool = True, width: float | None = None) -> None:
            style = rr.SeriesLines(
                names=name,
                colors=colors,
                visible_series=[visible],
                widths=None if width is None else [width],
            )
            log(path, style, static=True)

        def markers(path: str, archetype, color, radius: float) -> None:
            log(path, archetype.from_fields(colors=color, radii=radius), static=True)

        log(
            f"{root}/run",
            rr.AnyValues(controller=self.controller or "-", label=label or "-"),
            static=True,
        )
        for order, slot in enumerate(self.tasks):
            meta = slot.meta
            base = f"{root}/behaviors/{part(meta.name)}"
            log(
                base,
                rr.AnyValues(
                    name=meta.name,
                    type=meta.type_name,
                    unit=display_unit(meta.unit),
                    priority=meta.priority,
                    order=order,
                ),
                static=True,
            )
            series(f"{base}/error", label or meta.name, width=2.0)
            series(f"{base}/potential", f"{meta.name} U", visible=False)
            if meta.type_name in POINT_TYPES and meta.dim >= 3:
                target = f"{root}/scene/targets/{part(meta.name)}"
                # Three crosshair arms, then the error line: the colours go by strip.
                crosshair = np.vstack([np.repeat(_TARGET_COLOR[None], 3, axis=0), _CURRENT_COLOR])
                log(target, rr.LineStrips3D.from_fields(colors=crosshair, radii=0.004), static=True)
                markers(f"{target}/current", rr.Points3D, _CURRENT_COLOR, 0.008)
        for joint in self._joints:
            base = f"{root}/joints/{part(joint.name)}"
            series(f"{base}/position", f"{label} {joint.name}".strip())
            series(f"{base}/velocity", f"{label} {joint.name}".strip())
            series(f"{base}/torque", f"{label} {joint.name}".strip())
            for limits in ("position_limits", "torque_limits"):
                log(
                    f"{base}/{limits}",
                    rr.SeriesLines(
                        names=[f"{joint.name} min", f"{joint.name} max"],
                        colors=[_LIMIT_COLOR, _LIMIT_COLOR],
                        widths=[1.0, 1.0],
                    ),
                    static=True,
                )
        series(f"{root}/saturation", f"{label} saturated joints".strip())
        step = rr.components.InterpolationMode.StepAfter
        for priority in self.levels:
            base = f"{root}/levels/{part(str(priority))}"
            for quantity in LEVEL_QUANTITIES:
                short = {"min_singular_value": "σ_min", "log10_min_singular_value": "log₁₀ σ_min"}
                level = "supports" if priority < 0 else f"P{priority}"
                name = f"{label} {level} {short.get(quantity, quantity)}".strip()
                style = rr.SeriesLines(
                    names=name,
                    colors=colors,
                    interpolation_mode=step if quantity in ("rank", "dropped") else None,
                )
                log(f"{base}/{quantity}", style, static=True)
        markers(f"{root}/contacts", rr.Arrows3D, _CONTACT_COLOR, 0.004)
        markers(f"{root}/pushes", rr.Arrows3D, _PUSH_COLOR, 0.012)
        if self.robot.floating:
            markers(f"{root}/support/polygon", rr.LineStrips3D, _SUPPORT_COLOR, 0.004)
            markers(f"{root}/support/com", rr.Points3D, _SUPPORT_COLOR, 0.02)
            markers(f"{root}/support/capture_point", rr.Points3D, _CAPTURE_COLOR, 0.02)
            markers(f"{root}/support/wrenches", rr.Arrows3D, _WRENCH_COLOR, 0.006)

    # --- per step ---------------------------------------------------------------------------

    def log_step(self, time: float, data: mujoco.MjData, output: ControlOutput) -> None:
        """Buffer one control tick (no Rerun call, except a send every ``flush_every`` steps)."""
        if self.buffers.record(time, data, output):
            self.flush()

    def log_markers(self, time: float, name: str, points: np.ndarray) -> None:
        """Buffer extra world points (support polygon, CoM projection, ...) at ``world/markers``."""
        times, batches = self._markers.setdefault(name, ([], []))
        times.append(time)
        batches.append(np.array(points, dtype=float).reshape(-1, 3))

    # --- sending ----------------------------------------------------------------------------

    def flush(self) -> None:
        """Send the buffered steps as columns on the ``sim_time`` timeline."""
        n = self.buffers.count
        if n:
            self._send_steps(n)
            self.buffers.clear()
        for name, arrows in (("contacts", self.buffers.contacts), ("pushes", self.buffers.pushes)):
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
        if self.buffers.support_times:
            self._send_support()
        for name, (times, batches) in self._markers.items():
            if not times:
                continue
            path = f"{self.root}/world/markers/{part(name)}"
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

    def finish(self) -> None:
        """Send what is buffered, then what only the whole run gives: the limit lines' end, the
        reference paths and the waypoints (static). Idempotent."""
        self.flush()
        if self._finished:
            return
        self._finished = True
        if self._last_time is not None and self._last_time != self._limits_first_time:
            self._send_limits(np.array([self._last_time]))
        for slot in self.tasks:
            meta = slot.meta
            name = part(meta.name)
            if slot.path:
                path = np.concatenate(slot.path)
                path = path[np.isfinite(path).all(axis=1)]
                if len(path) > 1 and np.ptp(path, axis=0).max() > PATH_MOVES:
                    self.stream.log(
                        f"{self.root}/scene/paths/{name}",
                        rr.LineStrips3D([path], colors=_PATH_COLOR, radii=0.002),
                        static=True,
                    )
            knots = getattr(meta.trajectory, "_knots", None)
            if knots is not None and meta.type_name in POINT_TYPES and meta.dim >= 3:
                waypoints = np.asarray(knots[1], dtype=float)[:, :3]
                self.stream.log(
                    f"{self.root}/scene/waypoints/{name}",
                    rr.Points3D(waypoints, colors=_TARGET_COLOR[None], radii=0.012),
                    static=True,
                )

    def _send_support(self) -> None:
        times = self.buffers.support_times
        index = [rr.TimeColumn(TIMELINE, duration=np.asarray(times))]
        strips = [polygon for polygon in self.buffers.support_polygons if len(polygon)]
        lengths = np.array([1 if len(polygon) else 0 for polygon in self.buffers.support_polygons])
        self.stream.send_columns(
            f"{self.root}/support/polygon",
            indexes=index,
            columns=rr.LineStrips3D.columns(strips=strips).partition(lengths),
        )
        ones = np.ones(len(times), dtype=np.int64)
        for name, points in (
            ("com", self.buffers.com_points),
            ("capture_point", self.buffers.capture_points),
        ):
            self.stream.send_columns(
                f"{self.root}/support/{name}",
                indexes=index,
                columns=rr.Points3D.columns(positions=np.concatenate(points)).partition(ones),
            )
        self.buffers.support_times, self.buffers.support_polygons = [], []
        self.buffers.com_points, self.buffers.capture_points = [], []

    def log_phases(self, phases: Sequence[dict]) -> None:
        """A sequence's phases as a text log at ``phases`` on the ``sim_time`` timeline: one
        entry where each phase begins, and one where the last ends (the metrics' `phases`)."""
        if not phases:
            return
        prefix = f"{self.prefix}: " if self.prefix else ""
        times = [phase["start_s"] for phase in phases] + [phases[-1]["end_s"]]
        texts = [f"{prefix}phase {phases[0]['name']} begins"]
        texts += [
            f"{prefix}phase {after['name']} begins ({before['name']} ended by {before['ended_by']})"
            for before, after in itertools.pairwise(phases)
        ]
        texts.append(f"{prefix}phase {phases[-1]['name']} ended by {phases[-1]['ended_by']}")
        self.stream.send_columns(
            f"{self.root}/phases",
            indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(times, dtype=float))],
            columns=rr.TextLog.columns(text=texts, level=["INFO"] * len(texts)),
        )
        # The same, as data a reader (wbc plot) takes back without parsing the texts.
        self.stream.log(
            f"{self.root}/run/phases",
            rr.AnyValues(
                name=[phase["name"] for phase in phases],
                start_s=[float(phase["start_s"]) for phase in phases],
                end_s=[float(phase["end_s"]) for phase in phases],
            ),
            static=True,
        )

    def _send_batches(self, path: str, times: list[float], batches: list[np.ndarray], columns):
        lengths = np.array([len(batch) for batch in batches], dtype=np.int64)
        stacked = np.concatenate(batches) if lengths.sum() else np.zeros((0, 3))
        self.stream.send_columns(
            path,
            indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(times))],
            columns=columns(stacked, lengths),
        )

    def _scalars(self, path: str, times: np.ndarray, values: np.ndarray, index=None) -> None:
        """One scalar (a column of n) or several (n x k) per row at the given times.

        Building the column from a ScalarBatch with explicit offsets costs a few µs against
        ~17 µs for rr.Scalars.columns, and a flush sends a few hundred; ``index``, the times'
        column built once per flush, saves as much again.
        """
        values = np.ascontiguousarray(values, dtype=np.float64)
        width = 1 if values.ndim == 1 else values.shape[1]
        offsets = np.arange(len(times) + 1, dtype=np.int32) * width
        batch = rr.components.ScalarBatch(values.reshape(-1))
        self.stream.send_columns(
            path,
            indexes=index or [rr.TimeColumn(TIMELINE, duration=times)],
            columns=[rr.ComponentColumn(_SCALARS, batch, offsets=offsets)],
        )

    def _send_limits(self, times: np.ndarray) -> None:
        """Each joint's position and torque limits at these times: two points make the line."""
        rows = len(times)
        for joint in self._joints:
            base = f"{self.root}/joints/{part(joint.name)}"
            position = np.tile([joint.lower, joint.upper], (rows, 1))
            self._scalars(f"{base}/position_limits", times, position)
            if joint.torque_limit > 0.0:
                torque = np.tile([-joint.torque_limit, joint.torque_limit], (rows, 1))
                self._scalars(f"{base}/torque_limits", times, torque)

    def _send_steps(self, n: int) -> None:
        send = self.stream.send_columns
        root = self.root
        times = self.buffers.times[:n].copy()
        index = [rr.TimeColumn(TIMELINE, duration=times)]
        offsets = np.arange(n + 1, dtype=np.int32)
        translation_descriptor = rr.Transform3D.descriptor_translation()
        quaternion_descriptor = rr.Transform3D.descriptor_quaternion()

        descriptor = _SCALARS

        def scalars(path: str, values: np.ndarray) -> None:
            # The common case, one scalar per row: the flush's index and offsets, shared.
            batch = rr.components.ScalarBatch(np.ascontiguousarray(values, dtype=np.float64))
            send(
                path,
                indexes=index,
                columns=[rr.ComponentColumn(descriptor, batch, offsets=offsets)],
            )

        xpos, xquat = self.buffers.xpos[:n], self.buffers.xquat[:n]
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

        error, reference = self.buffers.error[:n], self.buffers.reference[:n]
        # The buffer holds the steps that end at the current one.
        first_step = self.buffers.step - n
        marker_rows = np.flatnonzero((first_step + np.arange(n)) % MARKER_EVERY == 0)
        for k, slot in enumerate(self.tasks):
            meta = slot.meta
            base = f"{root}/behaviors/{part(meta.name)}"
            task_error = error[:, slot.start : slot.stop]
            norm = np.sqrt((task_error * task_error).sum(axis=1))
            scalars(f"{base}/error", norm * display_scale(meta.unit))
            scalars(f"{base}/potential", self.buffers.potential[:n, k])
            task_reference = reference[:, slot.start : slot.stop]
            if not slot.has_reference and slot.keep_reference:
                slot.has_reference = bool(np.isfinite(task_reference).any())
            if not slot.has_reference:
                continue
            for axis in range(meta.dim):
                path = f"{base}/reference/{axis}"
                if not slot.reference_styled:
                    self.stream.log(
                        path,
                        rr.SeriesLines(names=f"{meta.name} ref[{axis}]", visible_series=[False]),
                        static=True,
                    )
                scalars(path, task_reference[:, axis])
            slot.reference_styled = True
            if meta.type_name in POINT_TYPES and meta.dim >= 3 and len(marker_rows):
                self._send_target(slot, times[marker_rows], task_reference, task_error, marker_rows)

        qpos, qvel, torque = self.buffers.qpos[:n], self.buffers.qvel[:n], self.buffers.torque[:n]
        positions = qpos[:, self._qpos_index]
        velocities = qvel[:, self._dof_index]
        for column, joint in enumerate(self._joints):
            base = f"{root}/joints/{part(joint.name)}"
            scalars(f"{base}/position", positions[:, column])
            scalars(f"{base}/velocity", velocities[:, column])
            scalars(f"{base}/torque", torque[:, joint.v_index])
        if self._limits_first_time is None:
            self._limits_first_time = float(times[0])
            self._send_limits(times[:1])
        self._last_time = float(times[-1])
        self._send_limit_events(times, positions)
        scalars(f"{root}/saturation", self.buffers.saturated[:n].sum(axis=1).astype(float))

        values = self.buffers.level_values[:n]
        with np.errstate(divide="ignore", invalid="ignore"):
            log_sigma = np.log10(values[:, :, 2])
        for j, priority in enumerate(self.levels):
            base = f"{root}/levels/{part(str(priority))}"
            for q, quantity in enumerate(LEVEL_QUANTITIES[:3]):
                scalars(f"{base}/{quantity}", values[:, j, q])
            scalars(f"{base}/log10_min_singular_value", log_sigma[:, j])

        if self.buffers.support_values is not None:
            self._send_support_wrenches(times, error, reference, marker_rows)
            supports = self.buffers.support_values[:n]
            for j, name in enumerate(self.buffers.support_names):
                base = f"{root}/supports/{part(name)}"
                for q, quantity in enumerate(SUPPORT_QUANTITIES):
                    scalars(f"{base}/{quantity}", supports[:, j, q])

    def _send_support_wrenches(self, times, error, reference, rows) -> None:
        """The contact forces the controller expects, as arrows at the support frames, at the
        marker rows (the frame's position is its reference minus its error)."""
        slots = {slot.meta.name.removeprefix("support/"): slot for slot in self.tasks}
        forces = self.buffers.support_forces
        assert forces is not None, "called for a run with supports"
        origins, vectors, lengths = [], [], []
        for row in rows.tolist():
            count = 0
            for j, name in enumerate(self.buffers.support_names):
                slot = slots.get(name)
                force = forces[row, j]
                if slot is None or not np.isfinite(force).all():
                    continue
                origin = (
                    reference[row, slot.start : slot.start + 3]
                    - error[row, slot.start : slot.start + 3]
                )
                if not np.isfinite(origin).all():
                    continue
                origins.append(origin)
                vectors.append(force * CONTACT_FORCE_SCALE)
                count += 1
            lengths.append(count)
        if not lengths:
            return
        shape = (-1, 3)
        self.stream.send_columns(
            f"{self.root}/support/wrenches",
            indexes=[rr.TimeColumn(TIMELINE, duration=times[rows])],
            columns=rr.Arrows3D.columns(
                vectors=np.array(vectors).reshape(shape), origins=np.array(origins).reshape(shape)
            ).partition(np.array(lengths, dtype=np.int64)),
        )

    def _send_target(self, slot, times, reference, error, rows) -> None:
        """Crosshair at the target and the error line to the current point, at marker rows."""
        target = reference[rows, :3]
        current = target - error[rows, :3]
        # The current point is the target minus the error (e = x_ref − x).
        active = np.isfinite(current).all(axis=1)
        target, current = target[active], current[active]
        arms = np.eye(3) * CROSSHAIR_HALF
        # Per marker row four two-point strips: the three arms, then the error line; one array
        # (strips x 2 x 3) goes to Rerun as one batch instead of a batch per strip.
        strips = np.empty((len(target), 4, 2, 3))
        strips[:, :3, 0] = target[:, None, :] - arms
        strips[:, :3, 1] = target[:, None, :] + arms
        strips[:, 3, 0] = target
        strips[:, 3, 1] = current
        strips = strips.reshape(-1, 2, 3)
        index = [rr.TimeColumn(TIMELINE, duration=times)]
        lengths = active.astype(np.int64)
        path = f"{self.root}/scene/targets/{part(slot.meta.name)}"
        # Rerun converts a (strips x points x 3) array in one piece (its numpy fast path), which
        # its type hints leave out.
        columns = rr.LineStrips3D.columns(strips=strips)  # type: ignore[arg-type]
        self.stream.send_columns(path, indexes=index, columns=columns.partition(lengths * 4))
        self.stream.send_columns(
            f"{path}/current",
            indexes=index,
            columns=rr.Points3D.columns(positions=current).partition(lengths),
        )
        slot.path.append(target)

    def _send_limit_events(self, times: np.ndarray, positions: np.ndarray) -> None:
        """A text entry at each tick where a joint reaches one of its limits."""
        side = limit_side(positions, self._lower, self._upper)
        reached = side != 0
        previous = np.vstack((self._at_limit[None], reached[:-1]))
        rows, columns = np.nonzero(reached & ~previous)
        self._at_limit = reached[-1].copy()
        if not len(rows):
            return
        texts = []
        for row, column in zip(rows.tolist(), columns.tolist(), strict=True):
            joint = self._joints[column]
            which = "upper" if side[row, column] > 0 else "lower"
            limit = joint.upper if which == "upper" else joint.lower
            self.limit_events.append((float(times[row]), joint.name, which, limit))
            texts.append(f"{joint.name} reached its {which} limit {limit:g}")
        self.stream.send_columns(
            f"{self.root}/events",
            indexes=[rr.TimeColumn(TIMELINE, duration=times[rows])],
            columns=rr.TextLog.columns(text=texts, level=["WARN"] * len(texts)),
        )
