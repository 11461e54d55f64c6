"""Behaviors as tasks: coordinates x(q) with an energy potential the controller minimizes.

A task implements four things, and the base class `Task` assembles the rest:

* `compute_jacobian`: J with ẋ = J v (m x n);
* `compute_drift`: J̇ v, the task acceleration when the joint accelerations are zero;
* `compute_error`: e, the direction that lowers the potential (x_ref − x for a tracking task);
* `start_value`: the value a relative target is measured from (only for tasks with targets).

From these the base computes the unit-mass command of the operational space formulation,
``F* = ẍ_ref + K_p e + K_d (ẋ_ref − J v)`` (the negative gradient of the potential
``U = ½ K_p ‖e‖²`` plus damping and feed-forward), the potential's value and the activation.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from wbcspec.robot import Robot
from wbcspec.state import RobotState
from wbcspec.trajectories import Schedule, Trajectory, smoothstep_array

AXES = "xyz"
# Barrier potentials enter the hierarchy over this outer fraction of their zone. Inside the ramp a
# barrier only partly owns its direction and lower levels share it, so the ramp is kept thin.
ACTIVATION_ZONE = 0.03


@dataclass
class TaskEvaluation:
    """One task at one tick.

    Attributes:
        jacobian: J (m x n).
        drift: J̇ v (m).
        error: e (m), in the task's unit.
        velocity: ẋ = J v (m).
        command: F*, the desired task acceleration (m).
        potential: value of the task's energy potential.
        activation: activation in [0, 1] (schedule blend times any per-row barrier activation),
            a scalar or per row; None when the task is fully active.
        reference: the reference value x_ref at this tick, or None when the task has no target.
    """

    jacobian: np.ndarray
    drift: np.ndarray
    error: np.ndarray
    velocity: np.ndarray
    command: np.ndarray
    potential: float
    activation: np.ndarray | float | None
    reference: np.ndarray | None


class Task(ABC):
    """Base of every behavior type.

    Args:
        name: behavior name (unique in a stack).
        dim: number of task coordinates m.
        stiffness: K_p of the unit-mass level [1/s²].
        damping: K_d [1/s].
        weight: trade-off against other tasks of the same priority level (≥ 0).
        target: reference trajectory, None for tasks defined by a potential only.
        schedule: when the task acts; default always.
    """

    type_name = "task"
    unit = "m"

    def __init__(
        self,
        name: str,
        dim: int,
        stiffness: float,
        damping: float,
        weight: float = 1.0,
        target: Trajectory | None = None,
        schedule: Schedule | None = None,
    ) -> None:
        self.name = name
        self.dim = dim
        self.stiffness = stiffness
        self.damping = damping
        self.weight = weight
        self.target = target
        self.schedule = schedule or Schedule()
        self._bound = False

    # --- what a behavior type implements --------------------------------------------------

    @abstractmethod
    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        """J (m x n) at the state."""

    @abstractmethod
    def compute_drift(self, state: RobotState) -> np.ndarray:
        """J̇ v (m) at the state."""

    @abstractmethod
    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        """e (m): the error that the potential's negative gradient follows."""

    def start_value(self, state: RobotState) -> np.ndarray:
        """Value a relative target starts from; tasks with targets override it."""
        raise NotImplementedError(f"{type(self).__name__} has no start value")

    def compute_row_activation(self, state: RobotState) -> np.ndarray | None:
        """Per-row activation for potentials that act only in a region; None means all rows."""
        return None

    def compute_potential(self, error: np.ndarray) -> float:
        """U(e) = ½ K_p ‖e‖²."""
        return 0.5 * self.stiffness * float(error @ error)

    def reference_derivatives(self, xd_ref: np.ndarray, xdd_ref: np.ndarray) -> tuple:
        """Map the trajectory's derivatives to task velocity coordinates (identity by default)."""
        return xd_ref, xdd_ref

    def command(
        self,
        state: RobotState,
        jacobian: np.ndarray,
        drift: np.ndarray,
        error: np.ndarray,
        velocity: np.ndarray,
        xd_ref: np.ndarray | None,
        xdd_ref: np.ndarray | None,
    ) -> np.ndarray:
        """F* = ẍ_ref + K_p e + K_d (ẋ_ref − ẋ)."""
        if xd_ref is None:
            return self.stiffness * error - self.damping * velocity
        return xdd_ref + self.stiffness * error + self.damping * (xd_ref - velocity)

    # --- assembly -------------------------------------------------------------------------

    def activation(self, time: float) -> float:
        return self.schedule.activation(time)

    def evaluate(self, state: RobotState) -> TaskEvaluation:
        """Everything the controller needs from this task at the current state."""
        jacobian = self.compute_jacobian(state)
        drift = self.compute_drift(state)
        velocity = jacobian @ state.v
        reference = xd_ref = xdd_ref = None
        if self.target is not None:
            if not self._bound:
                self.target.bind(self.start_value(state))
                self._bound = True
            reference, xd_ref, xdd_ref = self.target.sample(state.time - self.schedule.start)
            xd_ref, xdd_ref = self.reference_derivatives(xd_ref, xdd_ref)
        error = self.compute_error(state, reference)
        command = self.command(state, jacobian, drift, error, velocity, xd_ref, xdd_ref)
        activation = self.activation(state.time)
        row_activation = self.compute_row_activation(state)
        if row_activation is not None:
            activation = activation * row_activation
        elif activation == 1.0:
            activation = None
        return TaskEvaluation(
            jacobian=jacobian,
            drift=drift,
            error=error,
            velocity=velocity,
            command=command,
            potential=self.compute_potential(error),
            activation=activation,
            reference=reference,
        )

    def reset(self) -> None:
        """Forget the bound start value (before a new run)."""
        self._bound = False


def axis_indices(axes: str) -> np.ndarray:
    """Row indices of the selected axes, e.g. "xz" -> [0, 2]."""
    return np.array([AXES.index(axis) for axis in axes], dtype=int)


def _skew(vector: np.ndarray) -> np.ndarray:
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


class PointTask(Task):
    """Position of a point fixed on a frame (site or body), all or selected world axes [m].

    Args:
        frame_id: Pinocchio frame the point is attached to.
        point: the point in the frame's coordinates [m].
        axes: selected world axes, e.g. "xyz" or "z".
    """

    type_name = "position"
    unit = "m"

    def __init__(
        self,
        name: str,
        frame_id: int,
        point: np.ndarray | None = None,
        axes: str = "xyz",
        **kwargs,
    ) -> None:
        super().__init__(name, len(axes), **kwargs)
        self.frame_id = frame_id
        self.point = None if point is None or not np.any(point) else np.asarray(point, float)
        self.rows = axis_indices(axes)

    def _lever(self, state: RobotState) -> np.ndarray | None:
        if self.point is None:
            return None
        return state.frame_placement(self.frame_id).rotation @ self.point

    def position(self, state: RobotState) -> np.ndarray:
        placement = state.frame_placement(self.frame_id)
        lever = self._lever(state)
        full = placement.translation if lever is None else placement.translation + lever
        return full

    def start_value(self, state: RobotState) -> np.ndarray:
        return self.position(state)[self.rows].copy()

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        jacobian = state.frame_jacobian(self.frame_id)
        lever = self._lever(state)
        linear = jacobian[:3] if lever is None else jacobian[:3] - _skew(lever) @ jacobian[3:]
        return linear[self.rows]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        drift = state.frame_drift(self.frame_id)
        lever = self._lever(state)
        if lever is None:
            return drift[:3][self.rows]
        omega = state.frame_velocity(self.frame_id)[3:]
        linear = drift[:3] + np.cross(drift[3:], lever) + np.cross(omega, np.cross(omega, lever))
        return linear[self.rows]

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return reference - self.position(state)[self.rows]


class OrientationTask(Task):
    """Orientation of a frame; errors are rotation vectors in world axes [rad].

    The target trajectory is a rotation vector r(τ) applied on the left of the start
    orientation, R_ref = exp(r) R_start, or a constant absolute orientation. The angular velocity
    reference is taken as ṙ, exact when r keeps its direction (rotation about one axis).

    Args:
        frame_id: Pinocchio frame.
        absolute: constant absolute target orientation (3 x 3), replacing the trajectory.
    """

    type_name = "orientation"
    unit = "rad"

    def __init__(
        self, name: str, frame_id: int, absolute: np.ndarray | None = None, **kwargs
    ) -> None:
        super().__init__(name, 3, **kwargs)
        self.frame_id = frame_id
        self.absolute = absolute
        self.start_rotation: np.ndarray | None = None

    def start_value(self, state: RobotState) -> np.ndarray:
        self.start_rotation = state.frame_placement(self.frame_id).rotation.copy()
        return np.zeros(3)

    def reference_rotation(self, reference: np.ndarray) -> np.ndarray:
        if self.absolute is not None:
            return self.absolute
        return pin.exp3(reference) @ self.start_rotation

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return state.frame_jacobian(self.frame_id)[3:]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return state.frame_drift(self.frame_id)[3:]

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        rotation = state.frame_placement(self.frame_id).rotation
        return pin.log3(self.reference_rotation(reference) @ rotation.T)


class PoseTask(Task):
    """Position of a point on a frame and the frame's orientation: [position; rotation vector].

    Args:
        frame_id: Pinocchio frame.
        point: the point in the frame's coordinates [m].
        absolute: optional constant absolute orientation (3 x 3); the position part of such a
            target is the trajectory's.
    """

    type_name = "pose"
    unit = "m+rad"

    def __init__(
        self,
        name: str,
        frame_id: int,
        point: np.ndarray | None = None,
        absolute: np.ndarray | None = None,
        **kwargs,
    ) -> None:
        super().__init__(name, 6, **kwargs)
        gains = {"stiffness": self.stiffness, "damping": self.damping}
        self.translation = PointTask(name, frame_id, point, "xyz", **gains)
        self.rotation = OrientationTask(name, frame_id, absolute, **gains)

    def start_value(self, state: RobotState) -> np.ndarray:
        return np.concatenate(
            (self.translation.start_value(state), self.rotation.start_value(state))
        )

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        if self.translation.point is None:
            # The frame's own [linear; angular] Jacobian, in one call (supports use this).
            return state.frame_jacobian(self.translation.frame_id)
        return np.vstack(
            (self.translation.compute_jacobian(state), self.rotation.compute_jacobian(state))
        )

    def compute_drift(self, state: RobotState) -> np.ndarray:
        if self.translation.point is None:
            return state.frame_drift(self.translation.frame_id)
        return np.concatenate(
            (self.translation.compute_drift(state), self.rotation.compute_drift(state))
        )

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return np.concatenate(
            (
                self.translation.compute_error(state, reference[:3]),
                self.rotation.compute_error(state, reference[3:]),
            )
        )


class ComTask(Task):
    """Centre of mass of the whole robot, all or selected world axes [m]."""

    type_name = "com"
    unit = "m"

    def __init__(self, name: str, axes: str = "xyz", **kwargs) -> None:
        super().__init__(name, len(axes), **kwargs)
        self.rows = axis_indices(axes)

    def start_value(self, state: RobotState) -> np.ndarray:
        return state.com[self.rows].copy()

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return state.com_jacobian[self.rows]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return state.com_drift[self.rows]

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return reference - state.com[self.rows]


class PostureTask(Task):
    """Joint positions of all or a subset of the one-DOF joints [rad].

    Args:
        q_indices: the joints' indices in q.
        v_indices: the joints' indices in v.
    """

    type_name = "posture"
    unit = "rad"

    def __init__(self, name: str, q_indices: np.ndarray, v_indices: np.ndarray, nv: int, **kwargs):
        super().__init__(name, len(q_indices), **kwargs)
        self.q_indices = np.asarray(q_indices, dtype=int)
        self.v_indices = np.asarray(v_indices, dtype=int)
        self._jacobian = np.zeros((len(v_indices), nv))
        self._jacobian[np.arange(len(v_indices)), self.v_indices] = 1.0
        self._drift = np.zeros(len(v_indices))

    def start_value(self, state: RobotState) -> np.ndarray:
        return state.q[self.q_indices].copy()

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return self._jacobian

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return self._drift

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return reference - state.q[self.q_indices]


class JointLimitTask(Task):
    """One-sided quadratic barrier at each joint limit, acting only within ``margin`` of it.

    With d the distance to the nearer limit, each joint's coordinate is the penetration
    p = margin − d into the margin (positive inside), signed so that e points away from the limit;
    U = ½ K_p Σ p² over the joints inside their margin. A row's activation rises smoothly from 0
    at the edge of the margin to 1 at `ACTIVATION_ZONE` of the margin inside, so the barrier enters the
    hierarchy without a torque jump.

    Args:
        q_indices, v_indices: the joints' indices in q and v.
        lower, upper: the joints' limits.
        margin: width of the zone in which the barrier acts [rad or m].
    """

    type_name = "joint_limits"
    unit = "rad"

    def __init__(
        self,
        name: str,
        q_indices: np.ndarray,
        v_indices: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        margin: float,
        nv: int,
        **kwargs,
    ) -> None:
        super().__init__(name, len(q_indices), **kwargs)
        self.q_indices = np.asarray(q_indices, dtype=int)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.margin = margin
        self._posture = PostureTask(name, q_indices, v_indices, nv, stiffness=0.0, damping=0.0)

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return self._posture.compute_jacobian(state)

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return self._posture.compute_drift(state)

    def _penetrations(self, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        q = state.q[self.q_indices]
        into_lower = np.maximum(0.0, self.lower + self.margin - q)
        into_upper = np.maximum(0.0, q - (self.upper - self.margin))
        return into_lower, into_upper

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        into_lower, into_upper = self._penetrations(state)
        return into_lower - into_upper

    def compute_row_activation(self, state: RobotState) -> np.ndarray:
        into_lower, into_upper = self._penetrations(state)
        return smoothstep_array(
            np.maximum(into_lower, into_upper) / (ACTIVATION_ZONE * self.margin)
        )


class ObstacleTask(Task):
    """Distance between robot bodies and static obstacles, kept above ``threshold`` [m].

    One row per (body, obstacle) pair: the distance d between the body's geoms and the
    obstacle's, from MuJoCo's geometry (``mj_geomDistance``). With n the unit vector from the
    obstacle's nearest point to the body's, and p the body's nearest point (moving with the
    body), ḋ = nᵀ J_p v, and the drift is nᵀ (J̇_p v) + ‖(I − n nᵀ) ṗ‖² / (d + ρ), the
    curvature term of a point moving about a sphere of radius ρ (exact for sphere obstacles;
    ρ = ∞ for other shapes, exact on their flat faces). The potential U = ½ K_p (threshold − d)² acts only
    inside the threshold; a row's activation rises smoothly from 0 at (1 + `ACTIVATION_ZONE`)
    threshold to 1 at the threshold.

    Args:
        robot: the robot (for its MuJoCo geometry).
        body_names: robot bodies to keep away.
        obstacle_names: obstacle geoms.
        threshold: distance below which the potential acts [m].
    """

    type_name = "obstacle"
    unit = "m"

    def __init__(
        self,
        name: str,
        robot: Robot,
        body_names: list[str],
        obstacle_names: list[str],
        threshold: float,
        **kwargs,
    ) -> None:
        pairs = [(body, obstacle) for body in body_names for obstacle in obstacle_names]
        super().__init__(name, len(pairs), **kwargs)
        self.robot = robot
        self.threshold = threshold
        self.mj_data = mujoco.MjData(robot.mj_model)
        m = robot.mj_model
        self.pairs = []
        for body, obstacle in pairs:
            body_id = robot.mj_body_id(body)
            geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body_id]
            obstacle_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, obstacle)
            frame_id = robot.model.getFrameId(body, pin.FrameType.BODY)
            # Curvature of the obstacle's surface: a sphere's radius; flat faces have none.
            radius = np.inf
            if m.geom_type[obstacle_geom] == mujoco.mjtGeom.mjGEOM_SPHERE:
                radius = float(m.geom_size[obstacle_geom, 0])
            self.pairs.append((geoms, obstacle_geom, frame_id, radius))
        self._fromto = np.zeros(6)
        self._stamp: tuple | None = None
        self._distances = np.zeros(len(pairs))
        self._normals = np.zeros((len(pairs), 3))
        self._points = np.zeros((len(pairs), 3))

    def _measure(self, state: RobotState) -> None:
        """Nearest distances and points at the state (cached per state)."""
        stamp = (id(state), state.revision)
        if stamp == self._stamp:
            return
        self._stamp = stamp
        qpos, _ = self.robot.to_mujoco(state.q, state.v)
        self.mj_data.qpos[:] = qpos
        mujoco.mj_kinematics(self.robot.mj_model, self.mj_data)
        search = self.threshold * (1.0 + ACTIVATION_ZONE) + 0.5
        for row, (geoms, obstacle_geom, _, _) in enumerate(self.pairs):
            best = np.inf
            for geom in geoms:
                distance = mujoco.mj_geomDistance(
                    self.robot.mj_model, self.mj_data, geom, obstacle_geom, search, self._fromto
                )
                if distance < best:
                    best = distance
                    robot_point, obstacle_point = self._fromto[:3].copy(), self._fromto[3:].copy()
            if not np.isfinite(best) or best >= search:
                self._distances[row] = search
                self._normals[row] = 0.0
                self._points[row] = 0.0
                continue
            direction = robot_point - obstacle_point
            length = np.linalg.norm(direction)
            self._distances[row] = best
            self._normals[row] = direction / length if length > 1e-12 else 0.0
            self._points[row] = robot_point

    def distances(self, state: RobotState) -> np.ndarray:
        self._measure(state)
        return self._distances.copy()

    def _point_kinematics(self, state: RobotState, row: int):
        frame_id = self.pairs[row][2]
        lever = self._points[row] - state.frame_placement(frame_id).translation
        return frame_id, lever

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        self._measure(state)
        jacobian = np.zeros((self.dim, state.nv))
        for row in range(self.dim):
            if not self._normals[row].any():
                continue
            frame_id, lever = self._point_kinematics(state, row)
            frame_jacobian = state.frame_jacobian(frame_id)
            point_jacobian = frame_jacobian[:3] - _skew(lever) @ frame_jacobian[3:]
            jacobian[row] = self._normals[row] @ point_jacobian
        return jacobian

    def compute_drift(self, state: RobotState) -> np.ndarray:
        self._measure(state)
        drift = np.zeros(self.dim)
        for row in range(self.dim):
            normal = self._normals[row]
            if not normal.any():
                continue
            frame_id, lever = self._point_kinematics(state, row)
            frame_drift = state.frame_drift(frame_id)
            twist = state.frame_velocity(frame_id)
            omega = twist[3:]
            point_velocity = twist[:3] + np.cross(omega, lever)
            point_drift = (
                frame_drift[:3]
                + np.cross(frame_drift[3:], lever)
                + np.cross(omega, np.cross(omega, lever))
            )
            tangential = point_velocity - normal * (normal @ point_velocity)
            radius = self._distances[row] + self.pairs[row][3]
            drift[row] = normal @ point_drift + (tangential @ tangential) / radius
        return drift

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        self._measure(state)
        return np.maximum(0.0, self.threshold - self._distances)

    def compute_row_activation(self, state: RobotState) -> np.ndarray:
        self._measure(state)
        # Fully active at the threshold itself: inside, only this potential owns its direction.
        zone = ACTIVATION_ZONE * self.threshold
        depth = (self.threshold + zone - self._distances) / zone
        return smoothstep_array(depth)


class EffortTask(Task):
    """Least joint effort in whatever freedom the levels above leave: U = ½ ‖Γ‖² [N m].

    Written as a task with J = A and command F* − J̇v = −(b + g): the controller's residual for
    it is then the torque of the levels above, e = −Γ_above, and the level adds the torque in its
    free space that cancels as much of it as possible.
    """

    type_name = "effort"
    unit = "N m"

    def __init__(self, name: str, nv: int, **kwargs) -> None:
        super().__init__(name, nv, **kwargs)
        self._drift = np.zeros(nv)

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return state.mass_matrix

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return self._drift

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return -state.bias

    def compute_potential(self, error: np.ndarray) -> float:
        return 0.5 * float(error @ error)

    def command(self, state, jacobian, drift, error, velocity, xd_ref, xdd_ref) -> np.ndarray:
        return -state.bias
