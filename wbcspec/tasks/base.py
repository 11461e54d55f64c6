"""The base of every behavior type: coordinates x(q) with an energy potential the controller
minimizes, and the small geometric helpers the types share.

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

import numpy as np

from wbcspec import core
from wbcspec.state import RobotState
from wbcspec.trajectories import Schedule, Trajectory

if TYPE_CHECKING:
    from wbcspec.supports import Sole

# Joint indices into q or v: a list or an integer array.
Indices = Sequence[int] | np.ndarray

AXES = "xyz"
# A set-point's absent trajectory derivatives, for the compiled command.
_NO_VALUES = np.zeros(0)
_NO_VALUES.setflags(write=False)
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
        # The speed groups as (start, stop, V_max, order) rows, for the compiled command.
        self._group_rows: list[tuple[int, int, float, float]] = []
        # Whether the type keeps the base's command and potential (`_compiled_command`).
        self._inherits_command: bool | None = None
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
        return 0.5 * self.stiffness * float(error.dot(error))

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
        stiffness, damping = self.stiffness, self.damping
        if xd_ref is None or xdd_ref is None:  # a trajectory's sample gives both or neither
            plain = stiffness * error - damping * velocity
        else:
            plain = xdd_ref + stiffness * error + damping * (xd_ref - velocity)
        groups = self._bounded_groups()
        if not groups:
            return plain
        # ẋ_d = ẋ_ref + (K_p / K_d) e, the velocity the PD term asks for.
        desired = (stiffness / damping) * error
        if xd_ref is not None:
            desired += xd_ref
        bounded = None
        for rows, limit, order in groups:
            speed = vector_norm(desired[rows], order)
            if speed <= limit:
                continue
            scale = limit / speed
            if bounded is None:
                bounded = plain.copy()
            # The reference's acceleration scales with the square of the speed's scale: a
            # trajectory followed ν times as fast has ν² its acceleration.
            feed_forward = 0.0 if xdd_ref is None else scale * scale * xdd_ref[rows]
            bounded[rows] = feed_forward + damping * (scale * desired[rows] - velocity[rows])
        return plain if bounded is None else bounded

    def _bounded_groups(self) -> list[tuple[slice, float, float]]:
        """`speed_groups`, made once (none without damping: no desired velocity to bound)."""
        groups = self._speed_groups
        if groups is None:
            groups = self._speed_groups = self.speed_groups() if self.damping > 0.0 else []
            self._group_rows = [
                (*rows.indices(self.dim)[:2], limit, order) for rows, limit, order in groups
            ]
        return groups

    def _compiled_command(self, state: RobotState):
        """The compiled twin of `command` and `compute_potential` (`wbcspec._core.task_command`)
        for a state of the compiled core and a type that keeps the base's; None: this class's
        own (the reference)."""
        if state.core != "compiled" or core.compiled is None:
            return None
        inherited = self._inherits_command
        if inherited is None:
            kind = type(self)
            inherited = self._inherits_command = (
                kind.command is Task.command and kind.compute_potential is Task.compute_potential
            )
        return core.compiled.task_command if inherited else None

    # --- assembly -------------------------------------------------------------------------

    def activation(self, time: float) -> float:
        return self.schedule.activation(time)

    def compute_velocity(self, state: RobotState, jacobian: np.ndarray) -> np.ndarray:
        """ẋ = J v (m); a type whose J selects joints overrides it with the selection."""
        return jacobian @ state.v

    def evaluate(self, state: RobotState) -> TaskEvaluation:
        """Everything the controller needs from this task at the current state."""
        jacobian = self.compute_jacobian(state)
        drift = self.compute_drift(state)
        velocity = self.compute_velocity(state, jacobian)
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
        compiled = self._compiled_command(state)
        if compiled is None:
            command = self.command(state, jacobian, drift, error, velocity, xd_ref, xdd_ref)
            potential = self.compute_potential(error)
        else:
            self._bounded_groups()
            command, potential = compiled(
                error,
                velocity,
                _NO_VALUES if xd_ref is None else xd_ref,
                _NO_VALUES if xdd_ref is None else xdd_ref,
                self.stiffness,
                self.damping,
                self._group_rows,
            )
        return TaskEvaluation(
            jacobian=jacobian,
            drift=drift,
            error=error,
            velocity=velocity,
            command=command,
            potential=potential,
            activation=self.compute_row_activation(state),
            reference=reference,
        )

    def reset(self) -> None:
        """Forget the bound start value (before a new run)."""
        self._bound = False


def vector_norm(vector: np.ndarray, order: float) -> float:
    """‖vector‖ of the given order, as `np.linalg.norm` computes it (the same floating-point
    operations: √(x · x) for 2, max |xᵢ| for ∞) without its dispatch, which costs more than the
    norm of a short vector."""
    if order == 2.0:
        flat = vector.ravel(order="K")  # as numpy's: a strided view would sum in another order
        return math.sqrt(flat.dot(flat))
    if order == math.inf:
        return float(np.abs(vector).max())
    return float(np.linalg.norm(vector, order))


def axis_indices(axes: str) -> np.ndarray | slice:
    """Row indices of the selected axes, e.g. "xz" -> [0, 2]; all three as a slice (a view)."""
    if axes == AXES:
        return slice(None)
    return np.array([AXES.index(axis) for axis in axes], dtype=int)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors: numpy's general `np.cross` costs fifteen times more."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def skew(vector: np.ndarray) -> np.ndarray:
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def point_jacobian(frame_jacobian: np.ndarray, lever: np.ndarray) -> np.ndarray:
    """Linear Jacobian (3 x n) of the point at ``lever`` [m] from a frame's origin, from the
    frame's [linear; angular] Jacobian in world-aligned axes: J_v − [r]× J_ω."""
    return frame_jacobian[:3] - skew(lever) @ frame_jacobian[3:]


def point_drift(frame_drift: np.ndarray, omega: np.ndarray, lever: np.ndarray) -> np.ndarray:
    """J̇ v of that point [m/s²]: a + α × r + ω × (ω × r), from the frame's [linear; angular]
    drift (a, α) and angular velocity ω [rad/s]."""
    return frame_drift[:3] + cross(frame_drift[3:], lever) + cross(omega, cross(omega, lever))


def tangent_basis(normal: np.ndarray) -> np.ndarray:
    """Two orthonormal rows spanning the plane perpendicular to the unit `normal` (2 x 3)."""
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    first = cross(normal, helper)
    first /= np.linalg.norm(first)
    return np.vstack([first, cross(normal, first)])


class FramePoint:
    """A point fixed on a frame (its origin, or an offset in its coordinates [m]): position,
    Jacobian (3 x n), velocity and drift J̇ v, all in world axes."""

    def __init__(self, frame_id: int, point: np.ndarray | None = None) -> None:
        self.frame_id = frame_id
        self.point = None if point is None or not np.any(point) else np.asarray(point, float)

    def _lever(self, state: RobotState) -> np.ndarray | None:
        if self.point is None:
            return None
        return state.frame_rotation(self.frame_id) @ self.point

    def position(self, state: RobotState) -> np.ndarray:
        translation = state.frame_translation(self.frame_id)
        lever = self._lever(state)
        return translation.copy() if lever is None else translation + lever

    def jacobian(self, state: RobotState) -> np.ndarray:
        jacobian = state.frame_jacobian(self.frame_id)
        lever = self._lever(state)
        return jacobian[:3] if lever is None else point_jacobian(jacobian, lever)

    def velocity(self, state: RobotState) -> np.ndarray:
        twist = state.frame_velocity(self.frame_id)
        lever = self._lever(state)
        return twist[:3] if lever is None else twist[:3] + cross(twist[3:], lever)

    def drift(self, state: RobotState) -> np.ndarray:
        drift = state.frame_drift(self.frame_id)
        lever = self._lever(state)
        if lever is None:
            return drift[:3]
        return point_drift(drift, state.frame_velocity(self.frame_id)[3:], lever)
