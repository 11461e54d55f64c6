"""One run's per-tick buffers: what `RunRecorder` copies each control tick, until it sends
them to Rerun as columns (`wbcspec.recording.recorder`).

The copies are into preallocated numpy arrays (one row per tick, ``capacity`` rows); the arrows
(contact forces, pushes) and the support polygon, sampled at some ticks only, go into lists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from wbcspec.controller import ControlOutput
from wbcspec.recording.meta import TaskMeta
from wbcspec.recording.scene import convex_hull_2d
from wbcspec.robot import Robot
from wbcspec.simulator import contact_forces

CONTACT_EVERY = 10

CONTACT_FORCE_SCALE = 1e-3
"""Arrow length per newton of contact force [m/N]."""

PUSH_FORCE_SCALE = 2e-3
"""Arrow length per newton of push [m/N]."""

PUSH_REACH = 0.5
"""A push arrow's line is searched for the robot's surface from this far outside [m]."""

SUPPORT_QUANTITIES = (
    "normal_force",
    "friction_ratio",
    "pulling",
    "bound_active",
    "centre_of_pressure_x",
    "centre_of_pressure_y",
    "force_x",
    "force_y",
    "moment_x",
    "moment_y",
    "moment_z",
)

_VISIBLE_GROUPS = np.array([1, 1, 1, 0, 0, 0], dtype=np.uint8)


@dataclass
class Arrows:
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
class TaskSlot:
    meta: TaskMeta
    start: int
    stop: int
    keep_reference: bool = True
    has_reference: bool = False
    reference_styled: bool = False
    path: list[np.ndarray] = field(default_factory=list)


class TickBuffers:
    """The per-tick data of one run, ``capacity`` ticks at a time.

    Args:
        robot: the simulated robot.
        task_rows: per recorded behavior (name, first and last error column, its index, whether
            its reference is kept).
        levels: the priorities of the recorded levels.
        capacity: ticks buffered between two sends.
        push_points: per pushed MuJoCo body the push's point in the body's frame [m].
    """

    def __init__(
        self,
        robot: Robot,
        task_rows: list[tuple[str, int, int, int, bool]],
        levels: list[int],
        capacity: int,
        push_points: dict[int, np.ndarray],
    ) -> None:
        m = robot.mj_model
        self.model = m
        self.capacity = capacity
        self.task_rows = task_rows
        self.level_index = {priority: j for j, priority in enumerate(levels)}
        self.push_points = push_points
        columns = task_rows[-1][2] if task_rows else 0
        self.count = 0
        self.step = 0
        # Written in full here (np.full, not np.zeros' untouched pages): the loop's first pass
        # over the rows then takes no page faults.
        self.times = np.full(capacity, 0.0)
        self.xpos = np.full((capacity, m.nbody, 3), 0.0)
        self.xquat = np.full((capacity, m.nbody, 4), 0.0)
        self.qpos = np.full((capacity, m.nq), 0.0)
        self.qvel = np.full((capacity, m.nv), 0.0)
        self.torque = np.full((capacity, robot.nv), 0.0)
        self.saturated = np.full((capacity, robot.nv), False)
        self.error = np.full((capacity, columns), np.nan)
        self.reference = np.full((capacity, columns), np.nan)
        self.potential = np.full((capacity, len(task_rows)), np.nan)
        self.level_values = np.full((capacity, len(levels), 3), np.nan)
        # The controller's expected support wrenches: per support its normal force [N], friction
        # cone ratio and whether it pulls on the floor; allocated at the first floating tick.
        self.support_names: tuple[str, ...] = ()
        self.support_values: np.ndarray | None = None
        self.support_forces: np.ndarray | None = None
        self.contacts = Arrows()
        # Support polygon, CoM projection and capture point (floating base), sampled with the
        # contacts.
        self.floating = robot.floating
        self.static_geoms = robot.static_geoms
        self.support_times: list[float] = []
        self.support_polygons: list[np.ndarray] = []
        self.com_points: list[np.ndarray] = []
        self.capture_points: list[np.ndarray] = []
        self.ground_height = 0.0
        # Pushes: sampled every step while one acts, then cleared once.
        self.pushes = Arrows()
        # The recorded data's arrays, bound at its first tick: views of MuJoCo's memory, which
        # every step updates in place (an attribute of MjData makes a new view per access).
        self._data: mujoco.MjData | None = None
        self._views: tuple[np.ndarray, ...] = ()

    def record(self, time: float, data: mujoco.MjData, output: ControlOutput) -> bool:
        """Copy one control tick into the buffers; True when they are full (time to send)."""
        i = self.count
        if data is not self._data:
            self._data = data
            self._views = (data.xpos, data.xquat, data.qpos, data.qvel, data.xfrc_applied)
        xpos, xquat, qpos, qvel, applied = self._views
        self.times[i] = time
        self.xpos[i] = xpos
        self.xquat[i] = xquat
        self.qpos[i] = qpos
        self.qvel[i] = qvel
        self.torque[i] = output.torque
        self.saturated[i] = output.saturated
        evaluations = output.evaluations
        error, reference, potential = self.error[i], self.reference[i], self.potential[i]
        for name, start, stop, k, keep_reference in self.task_rows:
            evaluation = evaluations.get(name)
            if evaluation is None:
                continue
            error[start:stop] = evaluation.error
            potential[k] = evaluation.potential
            if keep_reference and evaluation.reference is not None:
                reference[start:stop] = evaluation.reference
        values = self.level_values[i]
        index = self.level_index
        for level in output.levels:
            j = index.get(level.priority)
            if j is not None:  # three scalars: a tuple would be converted to an array first
                row = values[j]
                row[0] = level.rank
                row[1] = level.dropped
                row[2] = level.min_singular_value
        supports = output.supports
        if supports is not None:
            if self.support_values is None or self.support_forces is None:
                self.support_names = tuple(name.removeprefix("support/") for name in supports.names)
                shape = (self.capacity, len(self.support_names), 3)
                self.support_values = np.full(
                    (self.capacity, len(self.support_names), len(SUPPORT_QUANTITIES)), np.nan
                )
                self.support_forces = np.full(shape, np.nan)
            row = self.support_values[i]
            row[:, 0] = supports.wrenches[:, 2]
            row[:, 1] = supports.friction_ratio
            row[:, 2] = supports.unilateral_violation
            if supports.bound_active is not None:
                row[:, 3] = supports.bound_active
            if supports.centre_of_pressure is not None:
                row[:, 4:6] = supports.centre_of_pressure[:, :2]
            row[:, 6:8] = supports.wrenches[:, :2]
            row[:, 8:11] = supports.wrenches[:, 3:6]
            self.support_forces[i] = supports.wrenches[:, :3]
        if self.step % CONTACT_EVERY == 0:
            if data.ncon or self.contacts.shown:
                self.sample_contacts(time, data)
            if self.floating:
                self.sample_support(time, data)
        # count_nonzero: `any`'s reduction costs a microsecond more on this small array.
        if self.pushes.shown or np.count_nonzero(applied):
            self.sample_pushes(time, data)
        self.step += 1
        self.count = i + 1
        return self.count >= self.capacity

    def clear(self) -> None:
        """Empty the per-step rows once they are sent (NaN: a behavior not evaluated)."""
        n = self.count
        self.error[:n] = np.nan
        self.reference[:n] = np.nan
        self.potential[:n] = np.nan
        self.level_values[:n] = np.nan
        if self.support_values is not None and self.support_forces is not None:
            self.support_values[:n] = np.nan
            self.support_forces[:n] = np.nan
        self.count = 0

    def sample_contacts(self, time: float, data: mujoco.MjData) -> None:
        origins, forces = contact_forces(self.model, data)
        self.contacts.append(time, origins, forces * CONTACT_FORCE_SCALE)

    def sample_support(self, time: float, data: mujoco.MjData) -> None:
        """Support polygon: hull of the ground contacts; CoM and capture point on the ground."""
        count = data.ncon
        polygon = np.zeros((0, 3))
        if count:
            first = data.contact.geom1[:count]
            second = data.contact.geom2[:count]
            on_ground = self.static_geoms[first] != self.static_geoms[second]
            points = np.array(data.contact.pos[:count], dtype=float).reshape(count, 3)[on_ground]
            if len(points):
                self.ground_height = float(points[:, 2].mean())
                hull = convex_hull_2d(points[:, :2])
                polygon = np.column_stack((hull, np.full(len(hull), self.ground_height)))
                # Closed strip.
                polygon = np.vstack((polygon, polygon[:1]))
        com = np.array(data.subtree_com[0], dtype=float)
        # The CoM's velocity: MuJoCo computes subtree velocities on demand only.
        mujoco.mj_subtreeVel(self.model, data)
        velocity = np.array(data.subtree_linvel[0], dtype=float)
        height = com[2] - self.ground_height
        gravity = -float(self.model.opt.gravity[2])
        capture = com.copy()
        if height > 0.0 and gravity > 0.0:
            capture[:2] += velocity[:2] / math.sqrt(gravity / height)
        com[2] = capture[2] = self.ground_height
        self.support_times.append(time)
        self.support_polygons.append(polygon)
        self.com_points.append(com[None])
        self.capture_points.append(capture[None])

    def sample_pushes(self, time: float, data: mujoco.MjData) -> None:
        """Arrows for the external forces on bodies: along the line of action through the point
        of application, ending where that line enters the robot (the arrow stays outside)."""
        forces = data.xfrc_applied[:, :3]
        pushed = np.flatnonzero(np.any(forces != 0.0, axis=1))
        origins, vectors = [], []
        for body in pushed.tolist():
            force = np.array(forces[body], dtype=float)
            vector = force * PUSH_FORCE_SCALE
            point = self.push_points.get(body)
            if point is not None:
                point = data.xpos[body] + data.xmat[body].reshape(3, 3) @ point
            else:
                # The point of the line of action nearest the centre of mass: c + f x t / |f|^2.
                torque = np.array(data.xfrc_applied[body, 3:], dtype=float)
                point = data.xipos[body] + np.cross(force, torque) / float(force @ force)
            direction = force / np.linalg.norm(force)
            start = point - direction * (PUSH_REACH + np.linalg.norm(vector))
            geom = np.zeros(1, dtype=np.int32)
            # Static geoms (floor, obstacles) excluded: the first robot surface on the way in.
            hit = mujoco.mj_ray(self.model, data, start, direction, _VISIBLE_GROUPS, 0, -1, geom)
            reach = float(np.linalg.norm(point - start))
            tip = start + direction * hit if 0.0 <= hit < reach else point
            origins.append(tip - vector)
            vectors.append(vector)
        shape = (len(vectors), 3)
        self.pushes.append(time, np.array(origins).reshape(shape), np.array(vectors).reshape(shape))
