"""Behaviors as tasks: coordinates x(q) with an energy potential the controller minimizes.

A task implements four things, and the base class `Task` assembles the rest:

* `compute_jacobian`: J with ẋ = J v (m x n);
* `compute_drift`: J̇ v, the task acceleration when the joint accelerations are zero;
* `compute_error`: e, the direction that lowers the potential (x_ref − x for a tracking task);
* `start_value`: the value a relative target is measured from (only for tasks with targets).

From these the base computes the unit-mass command of the operational space formulation,
``F* = ẍ_ref + K_p e + K_d (ẋ_ref − J v)`` (the negative gradient of the potential
``U = ½ K_p ‖e‖²`` plus damping and feed-forward), the potential's value and the activation.

**Bounded approach.** Written as a desired velocity, the command is
``F* = ẍ_ref + K_d (ẋ_d − ẋ)`` with ``ẋ_d = ẋ_ref + (K_p / K_d) e``. Far from its target a
tracking behavior would ask for a speed that grows with the error; following Khatib (1986, 1987)
the desired velocity is scaled to at most the behavior's ``max_speed``,
``ν = min(1, V_max / ‖ẋ_d‖)``, ``F* = ν² ẍ_ref + K_d (ν ẋ_d − ẋ)`` (a trajectory followed ν times
as fast has ν² its acceleration), so an out-of-reach target is
approached at V_max and then held at the reachable boundary with bounded effort. ν = 1, the
working range, is the plain PD command exactly. Each type has a default V_max in its unit per
second (`Task.default_max_speed`); a posture bounds its fastest joint.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import eigenpy
import mujoco
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from wbcspec.robot import Robot
from wbcspec.state import RobotState
from wbcspec.trajectories import Schedule, Trajectory, smoothstep_array

if TYPE_CHECKING:
    from wbcspec.supports import Sole

# Joint indices into q or v: a list or an integer array.
Indices = Sequence[int] | np.ndarray

AXES = "xyz"
# Barrier potentials enter the hierarchy over this outer fraction of their zone. Inside the ramp a
# barrier only partly owns its direction and lower levels share it, so the ramp is kept thin.
ACTIVATION_ZONE = 0.03


@dataclass(slots=True)
class TaskEvaluation:
    """One task at one tick.

    Attributes:
        jacobian: J (m x n).
        drift: J̇ v (m).
        error: e (m), in the task's unit.
        velocity: ẋ = J v (m).
        command: F*, the desired task acceleration (m).
        potential: value of the task's energy potential.
        activation: per row, the activation in [0, 1] of a potential that acts only in a region
            (a barrier's zone); None for a behavior whose rows are always active. The schedule
            (`Task.activation`) is the controller's to apply.
        reference: the reference value x_ref at this tick, or None when the task has no target.
    """

    jacobian: np.ndarray
    drift: np.ndarray
    error: np.ndarray
    velocity: np.ndarray
    command: np.ndarray
    potential: float
    activation: np.ndarray | None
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
    # The speed a command asks for at most, in the task's unit per second (see the module's
    # notes); None: the type's command is not bounded (barriers, effort).
    default_max_speed: float | None = None
    # A support's contact, set on the tasks of the supports where they are built (the compiler).
    sole: Sole

    def __init__(
        self,
        name: str,
        dim: int,
        stiffness: float,
        damping: float,
        weight: float = 1.0,
        target: Trajectory | None = None,
        schedule: Schedule | None = None,
        max_speed: float | None = None,
    ) -> None:
        self.name = name
        self.dim = dim
        self.stiffness = stiffness
        self.damping = damping
        self.weight = weight
        self.target = target
        self.schedule = schedule or Schedule()
        self.max_speed = self.default_max_speed if max_speed is None else max_speed
        self._speed_groups: list[tuple[slice, float, float]] | None = None
        self._bound = False

    def speed_groups(self) -> list[tuple[slice, float, float]]:
        """Rows whose desired velocity is bounded together: (rows, V_max, norm order).

        One group over every row, Euclidean norm, by default; a pose bounds its position and its
        rotation apart, a posture its fastest joint (the ∞-norm).
        """
        if self.max_speed is None or not math.isfinite(self.max_speed):
            return []
        return [(slice(None), self.max_speed, 2.0)]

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
        """F* = ẍ_ref + K_p e + K_d (ẋ_ref − ẋ), its desired velocity bounded by V_max."""
        if xd_ref is None or xdd_ref is None:  # a trajectory's sample gives both or neither
            plain = self.stiffness * error - self.damping * velocity
        else:
            plain = xdd_ref + self.stiffness * error + self.damping * (xd_ref - velocity)
        if self._speed_groups is None:
            self._speed_groups = self.speed_groups() if self.damping > 0.0 else []
        if not self._speed_groups:
            return plain
        # ẋ_d = ẋ_ref + (K_p / K_d) e, the velocity the PD term asks for.
        desired = (self.stiffness / self.damping) * error
        if xd_ref is not None:
            desired = desired + xd_ref
        bounded = None
        for rows, limit, order in self._speed_groups:
            speed = float(np.linalg.norm(desired[rows], order))
            if speed <= limit:
                continue
            scale = limit / speed
            if bounded is None:
                bounded = plain.copy()
            # The reference's acceleration scales with the square of the speed's scale: a
            # trajectory followed ν times as fast has ν² its acceleration.
            feed_forward = 0.0 if xdd_ref is None else scale * scale * xdd_ref[rows]
            bounded[rows] = feed_forward + self.damping * (scale * desired[rows] - velocity[rows])
        return plain if bounded is None else bounded

    # --- assembly -------------------------------------------------------------------------

    def activation(self, time: float) -> float:
        return self.schedule.activation(time)

    def evaluate(self, state: RobotState) -> TaskEvaluation:
        """Everything the controller needs from this task at the current state."""
        jacobian = self.compute_jacobian(state)
        drift = self.compute_drift(state)
        velocity = jacobian @ state.v
        reference = xd_ref = xdd_ref = None
        target = self.target
        if target is not None:
            if not self._bound:
                target.bind(self.start_value(state))
                self._bound = True
            tau = state.time - self.schedule.start
            if target.constant:
                # A set-point: the command is the PD term alone.
                reference = target.value_at(tau)
            else:
                reference, xd_ref, xdd_ref = target.sample(tau)
                xd_ref, xdd_ref = self.reference_derivatives(xd_ref, xdd_ref)
        error = self.compute_error(state, reference)
        command = self.command(state, jacobian, drift, error, velocity, xd_ref, xdd_ref)
        return TaskEvaluation(
            jacobian=jacobian,
            drift=drift,
            error=error,
            velocity=velocity,
            command=command,
            potential=self.compute_potential(error),
            activation=self.compute_row_activation(state),
            reference=reference,
        )

    def reset(self) -> None:
        """Forget the bound start value (before a new run)."""
        self._bound = False


def axis_indices(axes: str) -> np.ndarray | slice:
    """Row indices of the selected axes, e.g. "xz" -> [0, 2]; all three as a slice (a view)."""
    if axes == AXES:
        return slice(None)
    return np.array([AXES.index(axis) for axis in axes], dtype=int)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors: numpy's general `np.cross` costs fifteen times more."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _skew(vector: np.ndarray) -> np.ndarray:
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _point_jacobian(frame_jacobian: np.ndarray, lever: np.ndarray) -> np.ndarray:
    """Linear Jacobian (3 x n) of the point at ``lever`` [m] from a frame's origin, from the
    frame's [linear; angular] Jacobian in world-aligned axes: J_v − [r]× J_ω."""
    return frame_jacobian[:3] - _skew(lever) @ frame_jacobian[3:]


def _point_drift(frame_drift: np.ndarray, omega: np.ndarray, lever: np.ndarray) -> np.ndarray:
    """J̇ v of that point [m/s²]: a + α × r + ω × (ω × r), from the frame's [linear; angular]
    drift (a, α) and angular velocity ω [rad/s]."""
    return frame_drift[:3] + _cross(frame_drift[3:], lever) + _cross(omega, _cross(omega, lever))


class PointTask(Task):
    """Position of a point fixed on a frame (site or body), all or selected world axes [m].

    Args:
        frame_id: Pinocchio frame the point is attached to.
        point: the point in the frame's coordinates [m].
        axes: selected world axes, e.g. "xyz" or "z".
    """

    type_name = "position"
    unit = "m"
    default_max_speed = 1.0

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
        linear = jacobian[:3] if lever is None else _point_jacobian(jacobian, lever)
        return linear[self.rows]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        drift = state.frame_drift(self.frame_id)
        lever = self._lever(state)
        if lever is None:
            return drift[:3][self.rows]
        omega = state.frame_velocity(self.frame_id)[3:]
        linear = _point_drift(drift, omega, lever)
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
    default_max_speed = 3.0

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
        assert self.start_rotation is not None, "start_value binds the start rotation"
        if not reference.any():
            # A held orientation (the common case) needs no exponential.
            return self.start_rotation
        return pin.exp3(reference) @ self.start_rotation

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return state.frame_jacobian(self.frame_id)[3:]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return state.frame_drift(self.frame_id)[3:]

    def compute_error(self, state: RobotState, reference: np.ndarray) -> np.ndarray:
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
    default_max_speed = PointTask.default_max_speed

    def __init__(
        self,
        name: str,
        frame_id: int,
        point: np.ndarray | None = None,
        absolute: np.ndarray | None = None,
        max_angular_speed: float | None = None,
        **kwargs,
    ) -> None:
        super().__init__(name, 6, **kwargs)
        self.max_angular_speed = (
            OrientationTask.default_max_speed if max_angular_speed is None else max_angular_speed
        )
        gains = {"stiffness": self.stiffness, "damping": self.damping}
        self.translation = PointTask(name, frame_id, point, "xyz", **gains)
        self.rotation = OrientationTask(name, frame_id, absolute, **gains)

    def speed_groups(self) -> list[tuple[slice, float, float]]:
        """The position [m/s] and the rotation [rad/s] are bounded apart."""
        groups = []
        for rows, limit in ((slice(0, 3), self.max_speed), (slice(3, 6), self.max_angular_speed)):
            if limit is not None and math.isfinite(limit):
                groups.append((rows, limit, 2.0))
        return groups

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

    def compute_error(self, state: RobotState, reference: np.ndarray) -> np.ndarray:
        if self.translation.point is None:
            # One read of the frame's placement for both parts (supports take this path).
            placement = state.frame_placement(self.translation.frame_id)
            error = np.empty(6)
            error[:3] = reference[:3] - placement.translation
            target = self.rotation.reference_rotation(reference[3:])
            error[3:] = pin.log3(target @ placement.rotation.T)
            return error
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
    default_max_speed = 0.3

    def __init__(self, name: str, axes: str = "xyz", **kwargs) -> None:
        super().__init__(name, len(axes), **kwargs)
        self.rows = axis_indices(axes)

    def start_value(self, state: RobotState) -> np.ndarray:
        return state.com[self.rows].copy()

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        return state.com_jacobian[self.rows]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        return state.com_drift[self.rows]

    def compute_error(self, state: RobotState, reference: np.ndarray) -> np.ndarray:
        return reference - state.com[self.rows]


class PostureTask(Task):
    """Joint positions of all or a subset of the one-DOF joints [rad].

    Args:
        q_indices: the joints' indices in q.
        v_indices: the joints' indices in v.
    """

    type_name = "posture"
    unit = "rad"
    default_max_speed = 3.0

    def __init__(self, name: str, q_indices: Indices, v_indices: Indices, nv: int, **kwargs):
        super().__init__(name, len(q_indices), **kwargs)
        self.q_indices = np.asarray(q_indices, dtype=int)
        self.v_indices = np.asarray(v_indices, dtype=int)
        self._jacobian = np.zeros((len(v_indices), nv))
        self._jacobian[np.arange(len(v_indices)), self.v_indices] = 1.0
        self._drift = np.zeros(len(v_indices))

    def speed_groups(self) -> list[tuple[slice, float, float]]:
        """The fastest joint's speed is bounded [rad/s]: every joint keeps its share."""
        if self.max_speed is None or not math.isfinite(self.max_speed):
            return []
        return [(slice(None), self.max_speed, math.inf)]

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
        q_indices: Indices,
        v_indices: Indices,
        lower: ArrayLike,
        upper: ArrayLike,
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


# Witness points within this distance of a box face count as lying on it (MuJoCo's convex
# solver places them to about 1e-7 m).
FEATURE_TOLERANCE = 1e-6


def _tangent_basis(normal: np.ndarray) -> np.ndarray:
    """Two orthonormal rows spanning the plane perpendicular to the unit `normal` (2 x 3)."""
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    first = _cross(normal, helper)
    first /= np.linalg.norm(first)
    return np.vstack([first, _cross(normal, first)])


def _surface_patch(
    model: mujoco.MjModel, data: mujoco.MjData, geom: int, point: np.ndarray, tangent: np.ndarray
) -> tuple[str, np.ndarray, np.ndarray]:
    """Second-order shape of a convex geom's surface at its witness point.

    The surface's outward normal N turns at the rate ṁ = K s when the point slides over it at
    s [m/s] (K the shape operator [1/m], K = R⁻¹ with R the radii of curvature [m]). The
    relation is returned as two 2 x 3 matrices (C, S) with C s = S ṁ for tangent s and ṁ, so
    that sharp features (R = 0: the point cannot slide, C = I, S = 0) and flat ones (R = ∞: the
    normal cannot turn, C = 0, S = I) need no infinities.

    Args:
        model, data: MuJoCo model and data after kinematics.
        geom: the geom.
        point: the witness point on its surface, world [m].
        tangent: orthonormal basis (2 x 3) of the tangent plane, world.

    Returns:
        The feature ("vertex", "edge", "face", "sphere", "cylinder", "ellipsoid" or "point" for
        geom types without a model, treated as a point fixed on the geom), C and S.
    """
    kind = model.geom_type[geom]
    size = model.geom_size[geom]
    rotation = data.geom_xmat[geom].reshape(3, 3)
    local = rotation.T @ (point - data.geom_xpos[geom])
    sharp = (tangent, np.zeros((2, 3)))
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return "sphere", tangent, size[0] * tangent
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        if abs(local[2]) >= size[1]:
            return "sphere", tangent, size[0] * tangent
        return "cylinder", *_principal(tangent, rotation[:, 2], (np.inf, size[0]))
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        on_face = np.abs(local) >= size[:3] - FEATURE_TOLERANCE
        faces = int(np.count_nonzero(on_face))
        if faces >= 3:
            return "vertex", *sharp
        if faces == 2:
            edge = rotation[:, int(np.flatnonzero(~on_face)[0])]
            return "edge", *_principal(tangent, edge, (np.inf, 0.0))
        return "face", np.zeros((2, 3)), tangent
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        axes = size[:3]
        # The implicit surface Σ xᵢ²/aᵢ² = 1: gradient g = x/a², Hessian diag(1/a²), K = P H P/‖g‖.
        on_surface = local / np.sqrt(np.sum((local / axes) ** 2))
        gradient = on_surface / axes**2
        in_world = tangent @ rotation
        shape = (in_world / axes**2) @ in_world.T / np.linalg.norm(gradient)
        return "ellipsoid", shape @ tangent, tangent
    return "point", *sharp


def _principal(
    tangent: np.ndarray, direction: np.ndarray, radii: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """(C, S) of a surface with radius radii[0] along `direction` and radii[1] across it."""
    along = tangent.T @ (tangent @ direction)
    along /= np.linalg.norm(along)
    across = _cross(_cross(tangent[0], tangent[1]), along)
    rows_c, rows_s = [], []
    for unit, radius in zip((along, across), radii, strict=True):
        if np.isinf(radius):
            rows_c.append(np.zeros(3))
            rows_s.append(unit)
        else:
            rows_c.append(unit)
            rows_s.append(radius * unit)
    return np.array(rows_c), np.array(rows_s)


def _curvature_acceleration(
    distance: float,
    tangent: np.ndarray,
    sliding_velocity: np.ndarray,
    normal_rotation: np.ndarray,
    robot_patch: tuple[np.ndarray, np.ndarray],
    obstacle_patch: tuple[np.ndarray, np.ndarray],
) -> float:
    """d̈ − nᵀ a_p: the part of the distance's acceleration due to the witness points moving.

    Solves for the normal's rate ṅ and the slides s_r, s_o (tangent-plane coordinates) from
    ``d ṅ = u + s_r − s_o``, ``C_o s_o = S_o ṅ`` and ``C_r s_r = S_r (w − ṅ)``, and returns
    ``uᵀ ṅ − wᵀ s_r`` (see `ObstacleTask`). Least squares, least norm when the two surfaces are
    flat along a common direction (parallel faces, edges or axes): there the witness points
    are not unique and d has no second derivative.

    Args:
        distance: d [m].
        tangent: basis of the tangent plane (2 x 3).
        sliding_velocity: u, the robot point's velocity [m/s] (world; its tangent part is used).
        normal_rotation: w = ω × n [1/s] (world).
        robot_patch, obstacle_patch: (C, S) of the two surfaces from `_surface_patch`.
    """
    u = tangent @ sliding_velocity
    w = tangent @ normal_rotation
    robot_c, robot_s = (m @ tangent.T for m in robot_patch)
    obstacle_c, obstacle_s = (m @ tangent.T for m in obstacle_patch)
    # Unknowns [ṅ, s_r, s_o], two tangent coordinates each.
    system = np.zeros((6, 6))
    system[0, 0] = system[1, 1] = distance
    system[0, 2] = system[1, 3] = -1.0
    system[0, 4] = system[1, 5] = 1.0
    system[2:4, 0:2] = -obstacle_s
    system[2:4, 4:6] = obstacle_c
    system[4:6, 0:2] = robot_s
    system[4:6, 2:4] = robot_c
    right = np.zeros(6)
    right[0:2] = u
    right[4:6] = robot_s @ w
    # Least norm through Eigen's complete orthogonal decomposition (rank-revealing).
    solution = eigenpy.CompleteOrthogonalDecomposition(system).solve(right)
    normal_rate, robot_slide = solution[:2], solution[2:4]
    return float(u @ normal_rate - w @ robot_slide)


class ObstacleTask(Task):
    """Signed distance between robot bodies and static obstacles, kept above ``threshold`` [m].

    One row per (body, obstacle) pair: the signed distance d between the nearest of the body's
    geoms, A, and the obstacle geom, B (both convex), from MuJoCo's geometry
    (``mj_geomDistance``; negative when they overlap). The potential U = ½ K_p (threshold − d)²
    acts only inside the threshold; a row's activation rises smoothly from 0 at
    (1 + `ACTIVATION_ZONE`) threshold to 1 at the threshold. Distances are measured out to that
    edge of the zone: a row beyond it does not act, reads as at the edge, and has a zero
    Jacobian and drift (MuJoCo's distance search stops there, which keeps the far pairs cheap).

    **Kinematics.** Notation (world axes): p_r ∈ ∂A and p_o ∈ ∂B the witness points [m], with
    p_r − p_o = d n and n the unit normal from the obstacle to the robot (the outward normal of B
    at p_o, the inward one of A at p_r); P = I − n nᵀ projects on the tangent plane. The body
    moves with angular velocity ω [rad/s]; v_p and a_p = J̇_p v are the velocity [m/s] and the
    zero-joint-acceleration acceleration [m/s²] of the body point at p_r; u = P v_p;
    w = ω × n [1/s] is the rate at which n would turn if it were fixed on the body. The witness
    points slide over the surfaces: s_r = ṗ_r − v_p, s_o = ṗ_o [m/s], both tangent.

    * ḋ = nᵀ(ṗ_r − ṗ_o) = nᵀ v_p (the slides are tangent), so J = nᵀ J_p.
    * d̈ = ṅᵀ v_p + nᵀ d/dt v_p(p_r(t)) = nᵀ a_p + uᵀ ṅ + nᵀ(ω × s_r), since the body's velocity
      field read at a moving point changes by ω × s_r besides a_p. So
      ``d̈ = nᵀ J̇_p v + uᵀ ṅ − wᵀ s_r``  (the drift, at v̇ = 0).
    * ṅ and the slides follow from the surfaces' radii of curvature R [m] (inverse shape
      operators on the tangent plane; R = r I on a sphere of radius r, ∞ along a flat direction,
      0 across a sharp one): the tangent part of ṗ_r − ṗ_o = ḋ n + d ṅ gives
      d ṅ = u + s_r − s_o; B's normal turns as its witness slides, ṅ = R_B⁻¹ s_o; A's normal
      turns with the body and as its witness slides, ṅ = w − R_A⁻¹ s_r. Hence
      ``(d + R_A + R_B) ṅ = u + R_A w`` and
      ``d̈ = nᵀ J̇_p v + (u + R_A w)ᵀ (d + R_A + R_B)⁻¹ (u + R_A w) − wᵀ R_A w``  [m/s²].

    The cases (robot feature · obstacle feature):

    * vertex (R_A = 0) · sphere of radius r: d̈ = nᵀ a_p + ‖u‖² / (d + r); · box face (R_B = ∞):
      d̈ = nᵀ a_p (the witness point is fixed on the body).
    * face (R_A = ∞: ṅ = w, the normal turns with the body) · sphere: d̈ = nᵀ a_p + 2 uᵀw
      − (d + r) ‖w‖²; · box vertex (R_B = 0): d̈ = nᵀ a_p + 2 uᵀw − d ‖w‖².
    * edges (R = ∞ along, 0 across), capsule sides (∞ along the axis, the radius across),
      capsule caps and spheres (r I) and ellipsoids (R from the Hessian of Σ xᵢ²/aᵢ² at the
      witness point) in any combination: the same relations, solved per principal direction
      (`_curvature_acceleration`). The robot's geom types of the bundled humanoid (box, capsule,
      ellipsoid) and the obstacle shapes (sphere, box, capsule) are all covered; other robot
      geom types (cylinders, meshes) are treated as a point fixed on the body (exact at their
      vertices only).

    Where A and B are flat along a common direction (parallel faces, an edge or a capsule axis
    parallel to a face or to another) the witness points are not unique and d has no second
    derivative: it has a kink as soon as the pair tilts. There no closed form exists; the
    least-squares, least-norm slides are used, exact while the pair does not tilt.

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
            self.pairs.append((geoms, obstacle_geom, frame_id))
        self._fromto = np.zeros(6)
        self._stamp: tuple | None = None
        self._distances = np.zeros(len(pairs))
        self._normals = np.zeros((len(pairs), 3))
        self._points = np.zeros((len(pairs), 3))
        # Per row: tangent basis, robot and obstacle surface patches, feature names.
        self._patches: list[tuple | None] = [None] * len(pairs)

    def _measure(self, state: RobotState) -> None:
        """Nearest distances, points and surface patches at the state (cached per state)."""
        stamp = (id(state), state.revision)
        if stamp == self._stamp:
            return
        self._stamp = stamp
        m, data = self.robot.mj_model, self.mj_data
        qpos, _ = self.robot.to_mujoco(state.q, state.v)
        data.qpos[:] = qpos
        mujoco.mj_kinematics(m, data)
        search = self.threshold * (1.0 + ACTIVATION_ZONE)
        for row, (geoms, obstacle_geom, _) in enumerate(self.pairs):
            best, nearest = np.inf, -1
            robot_point = obstacle_point = self._fromto[:3]  # set with `best` below
            for geom in geoms:
                distance = mujoco.mj_geomDistance(
                    m, data, geom, obstacle_geom, search, self._fromto
                )
                if distance < best:
                    best, nearest = distance, geom
                    robot_point, obstacle_point = self._fromto[:3].copy(), self._fromto[3:].copy()
            # p_r − p_o = d n with the signed d: dividing by d (not by the length) keeps n
            # pointing from the obstacle to the robot when they overlap.
            if not np.isfinite(best) or best >= search or abs(best) < 1e-12:
                self._distances[row] = min(best, search) if np.isfinite(best) else search
                self._normals[row] = 0.0
                self._points[row] = 0.0
                self._patches[row] = None
                continue
            normal = (robot_point - obstacle_point) / best
            normal /= np.linalg.norm(normal)
            self._distances[row] = best
            self._normals[row] = normal
            self._points[row] = robot_point
            tangent = _tangent_basis(normal)
            robot_feature, *robot_patch = _surface_patch(m, data, nearest, robot_point, tangent)
            obstacle_feature, *obstacle_patch = _surface_patch(
                m, data, obstacle_geom, obstacle_point, tangent
            )
            self._patches[row] = (
                tangent,
                tuple(robot_patch),
                tuple(obstacle_patch),
                (robot_feature, obstacle_feature),
            )

    def distances(self, state: RobotState) -> np.ndarray:
        self._measure(state)
        return self._distances.copy()

    def contact_features(self, state: RobotState) -> list[tuple[str, str] | None]:
        """Per row, the features the witness points lie on (robot's, obstacle's), e.g.
        ("face", "sphere"); None for a row whose obstacle is out of reach."""
        self._measure(state)
        return [None if patch is None else patch[3] for patch in self._patches]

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
            point_jacobian = _point_jacobian(frame_jacobian, lever)
            jacobian[row] = self._normals[row] @ point_jacobian
        return jacobian

    def compute_drift(self, state: RobotState) -> np.ndarray:
        self._measure(state)
        drift = np.zeros(self.dim)
        for row in range(self.dim):
            normal, patch = self._normals[row], self._patches[row]
            if patch is None or not normal.any():  # no patch: the pair is out of range
                continue
            tangent, robot_patch, obstacle_patch, _ = patch
            frame_id, lever = self._point_kinematics(state, row)
            twist = state.frame_velocity(frame_id)
            omega = twist[3:]
            point_velocity = twist[:3] + _cross(omega, lever)
            point_drift = _point_drift(state.frame_drift(frame_id), omega, lever)
            drift[row] = normal @ point_drift + _curvature_acceleration(
                self._distances[row],
                tangent,
                point_velocity,
                _cross(omega, normal),
                robot_patch,
                obstacle_patch,
            )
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


class _FramePoint:
    """A point fixed on a frame (its origin, or an offset in its coordinates [m]): position,
    Jacobian (3 x n), velocity and drift J̇ v, all in world axes."""

    def __init__(self, frame_id: int, point: np.ndarray | None = None) -> None:
        self.frame_id = frame_id
        self.point = None if point is None or not np.any(point) else np.asarray(point, float)

    def _lever(self, state: RobotState) -> np.ndarray | None:
        if self.point is None:
            return None
        return state.frame_placement(self.frame_id).rotation @ self.point

    def position(self, state: RobotState) -> np.ndarray:
        translation = state.frame_placement(self.frame_id).translation
        lever = self._lever(state)
        return translation.copy() if lever is None else translation + lever

    def jacobian(self, state: RobotState) -> np.ndarray:
        jacobian = state.frame_jacobian(self.frame_id)
        lever = self._lever(state)
        return jacobian[:3] if lever is None else _point_jacobian(jacobian, lever)

    def velocity(self, state: RobotState) -> np.ndarray:
        twist = state.frame_velocity(self.frame_id)
        lever = self._lever(state)
        return twist[:3] if lever is None else twist[:3] + _cross(twist[3:], lever)

    def drift(self, state: RobotState) -> np.ndarray:
        drift = state.frame_drift(self.frame_id)
        lever = self._lever(state)
        if lever is None:
            return drift[:3]
        return _point_drift(drift, state.frame_velocity(self.frame_id)[3:], lever)


def _perpendicular_basis(axis: np.ndarray) -> np.ndarray:
    """Two orthonormal columns spanning the plane perpendicular to the unit ``axis`` (3 x 2)."""
    return _tangent_basis(axis).T


class LookAtTask(Task):
    """A frame's axis pointed at a world point or at a point on another frame: 2 coordinates.

    Notation (world axes unless said): R the frame's rotation, ω its angular velocity, a the
    pointing axis and B = [b₁ b₂] two unit axes perpendicular to it (both in the frame's
    coordinates), o the frame's origin, p the target point, d = p − o, r = ‖d‖ [m],
    u = d / r the direction to the target and P = I − u uᵀ.

    The coordinates are the target's direction seen from the frame, off the pointing axis:
    ``x = Bᵀ Rᵀ u`` (the sines of the two angles between a and u, about [rad] when small), and
    the error is e = −x: the potential U = ½ K_p ‖x‖² = ½ K_p sin²θ is least with the axis on
    the target (θ the angle between them; a start more than 90° away turns the axis' back to it).

    * u̇ = P ḋ / r with ḋ = ṗ − ȯ; d/dt (Rᵀ u) = Rᵀ z with z = u̇ − ω × u, so
      ``J = Bᵀ Rᵀ (P (J_p − J_o) / r + [u]× J_ω)``.
    * At zero joint acceleration (a_p, a_o the points' drifts, α the frame's angular drift):
      ``J̇ v = Bᵀ Rᵀ (ż − ω × z)`` with ż = ü − α × u − ω × u̇,
      ü = (P d̈ − (u̇ uᵀ + u u̇ᵀ) ḋ) / r − u̇ ṙ / r, d̈ = a_p − a_o and ṙ = uᵀ ḋ.

    The direction is undefined with the target at the frame's origin (r = 0).

    Args:
        frame_id: the frame whose axis points.
        axis: the pointing axis in the frame's coordinates (normalized here).
        point: a fixed target point in world [m] (with ``target_frame`` None), or the target
            point in ``target_frame``'s coordinates.
        target_frame: a frame carrying the target point, or None for a fixed world point.
    """

    type_name = "look_at"
    # Its coordinates are sines of the angles off the target, ≈ rad near it: ≈ 3 rad/s.
    default_max_speed = 3.0
    unit = "rad"

    def __init__(
        self,
        name: str,
        frame_id: int,
        axis: np.ndarray,
        point: np.ndarray,
        target_frame: int | None = None,
        **kwargs,
    ) -> None:
        super().__init__(name, 2, **kwargs)
        self.origin = _FramePoint(frame_id)
        self.axis = np.asarray(axis, float) / np.linalg.norm(axis)
        self.basis = _perpendicular_basis(self.axis)
        self.world_point: np.ndarray | None = (
            None if target_frame is not None else np.asarray(point, float)
        )
        self.goal = None if target_frame is None else _FramePoint(target_frame, point)

    def _goal(self, state: RobotState) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Target point p [m], its Jacobian (None when fixed), its velocity [m/s]."""
        if self.world_point is not None:
            return self.world_point, None, np.zeros(3)
        assert self.goal is not None, "a world point or a goal frame"
        return self.goal.position(state), self.goal.jacobian(state), self.goal.velocity(state)

    def _direction(self, state: RobotState):
        p, goal_jacobian, goal_velocity = self._goal(state)
        offset = p - self.origin.position(state)
        distance = float(np.linalg.norm(offset))
        direction = offset / distance
        return direction, distance, goal_jacobian, goal_velocity

    def _frame_axes(self, state: RobotState) -> np.ndarray:
        """R B: the two perpendicular axes in world (3 x 2)."""
        return state.frame_placement(self.origin.frame_id).rotation @ self.basis

    def coordinates(self, state: RobotState) -> np.ndarray:
        direction, *_ = self._direction(state)
        return self._frame_axes(state).T @ direction

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        direction, distance, goal_jacobian, _ = self._direction(state)
        frame_jacobian = state.frame_jacobian(self.origin.frame_id)
        offset_jacobian = -frame_jacobian[:3]
        if goal_jacobian is not None:
            offset_jacobian = offset_jacobian + goal_jacobian
        projector = np.eye(3) - np.outer(direction, direction)
        rate = projector @ offset_jacobian / distance + _skew(direction) @ frame_jacobian[3:]
        return self._frame_axes(state).T @ rate

    def compute_drift(self, state: RobotState) -> np.ndarray:
        direction, distance, _, goal_velocity = self._direction(state)
        frame_id = self.origin.frame_id
        twist = state.frame_velocity(frame_id)
        omega = twist[3:]
        frame_drift = state.frame_drift(frame_id)
        goal_drift = np.zeros(3) if self.goal is None else self.goal.drift(state)
        offset_rate = goal_velocity - twist[:3]
        offset_acceleration = goal_drift - frame_drift[:3]
        distance_rate = float(direction @ offset_rate)
        direction_rate = (offset_rate - direction * distance_rate) / distance
        direction_acceleration = (
            offset_acceleration
            - direction * float(direction @ offset_acceleration)
            - direction_rate * distance_rate
            - direction * float(direction_rate @ offset_rate)
        ) / distance - direction_rate * distance_rate / distance
        z = direction_rate - _cross(omega, direction)
        z_rate = (
            direction_acceleration
            - _cross(frame_drift[3:], direction)
            - _cross(omega, direction_rate)
        )
        return self._frame_axes(state).T @ (z_rate - _cross(omega, z))

    def compute_error(self, state: RobotState, reference: np.ndarray | None) -> np.ndarray:
        return -self.coordinates(state)


class DistanceTask(Task):
    """Distance between two points on two frames [m]: 1 coordinate.

    With p_a, p_b the points (world), d = p_b − p_a, r = ‖d‖ and u = d / r:

    * ṙ = uᵀ ḋ, so ``J = uᵀ (J_b − J_a)``;
    * r̈ = uᵀ d̈ + ‖P ḋ‖² / r with P = I − u uᵀ, so at zero joint acceleration
      ``J̇ v = uᵀ (a_b − a_a) + ‖P ḋ‖² / r`` (a the points' drifts).

    The error is x_ref − r. The distance has no direction, and no derivative, at r = 0.

    Args:
        frame_id, point: the first frame and the point on it (its coordinates) [m].
        other_frame_id, other_point: the second.
    """

    type_name = "distance"
    default_max_speed = 1.0
    unit = "m"

    def __init__(
        self,
        name: str,
        frame_id: int,
        other_frame_id: int,
        point: np.ndarray | None = None,
        other_point: np.ndarray | None = None,
        **kwargs,
    ) -> None:
        super().__init__(name, 1, **kwargs)
        self.first = _FramePoint(frame_id, point)
        self.second = _FramePoint(other_frame_id, other_point)

    def _offset(self, state: RobotState) -> tuple[np.ndarray, float]:
        offset = self.second.position(state) - self.first.position(state)
        distance = float(np.linalg.norm(offset))
        return offset / distance, distance

    def distance(self, state: RobotState) -> float:
        return self._offset(state)[1]

    def start_value(self, state: RobotState) -> np.ndarray:
        return np.array([self.distance(state)])

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        direction, _ = self._offset(state)
        return (direction @ (self.second.jacobian(state) - self.first.jacobian(state)))[None]

    def compute_drift(self, state: RobotState) -> np.ndarray:
        direction, distance = self._offset(state)
        offset_rate = self.second.velocity(state) - self.first.velocity(state)
        sliding = offset_rate - direction * float(direction @ offset_rate)
        acceleration = self.second.drift(state) - self.first.drift(state)
        return np.array([float(direction @ acceleration) + float(sliding @ sliding) / distance])

    def compute_error(self, state: RobotState, reference: np.ndarray) -> np.ndarray:
        return reference - self.distance(state)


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
