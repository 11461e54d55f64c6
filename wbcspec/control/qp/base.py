"""What both QP controllers share: one tick's problem (its unknowns, the supports' rows, the
bounds), the solve of one QP with its bound rows, and the output (`wbcspec.control.qp`).

(About 520 lines, one class: the two controllers differ only in how they call `_solve` on the
problem `_problem` builds; splitting the class would put the halves of one QP apart.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import daqp
import eigenpy
import numpy as np

from wbcspec.bounds import JointBounds
from wbcspec.controller import (
    ControllerSettings,
    ControlOutput,
    Level,
    LevelDiagnostics,
)
from wbcspec.controller_names import ControllerName
from wbcspec.robot import Robot
from wbcspec.state import RobotState
from wbcspec.supports import (
    SupportSplit,
)
from wbcspec.tasks import Task, TaskEvaluation

# daqp's constraint types (its `sense` argument).
INEQUALITY = 0
SOFT = 8
# A bound row whose largest coefficient lies below this [N m, N or 1 per unit step] is one the
# step cannot move.
MOVABLE = 1e-10
# A commanded torque beyond its limit by more than this [N m] (the solver's tolerance) counts
# as saturated.
SATURATION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class QPSettings:
    """Numerical choices of the QP controllers.

    Attributes:
        level_weight_ratio: ρ, the weight ratio between consecutive levels of `weighted_qp`
            (level k's behaviors weigh weight · ρ^(−k)).
        regularization: ε relative to the least level weight: ‖v̇ + K_d v‖² weighs
            ε ρ^(1−L) in `weighted_qp` (L levels) [(s²/rad)²].
        force_regularization: ε_f, the weight of the internal contact wrenches ‖y_f‖² [1/N²].
        stillness: δ, the Hessian of the directions a level of `hierarchical_qp` does not see.
    """

    level_weight_ratio: float = 100.0
    regularization: float = 1e-4
    force_regularization: float = 1e-4
    stillness: float = 1e-4


class AccelerationBounds(Protocol):
    """Joint-acceleration bounds from position and velocity limits, as `wbcspec.bounds`'s
    `JointBounds` gives them."""

    v_indices: np.ndarray
    """The bounded velocity coordinates."""

    def acceleration_bounds(self, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) on v̇ at ``v_indices`` [rad/s² or m/s²]."""
        ...


@dataclass
class Problem:
    """One tick's QP data shared by every level: the equalities eliminated, the bound rows.

    Attributes:
        start_acceleration: v̇₀, the supports' least-norm solution (zeros on a fixed base).
        free: Z_v, orthonormal basis of null(J_s) (None: the identity, a fixed base).
        force_map: P A_b (wrenches per unit v̇); None on a fixed base.
        force_offset: P h_b.
        internal: Z_f, the internal wrenches (columns).
        torque_rows: τ_act = torque_rows @ [v̇; f] + torque_offset.
        contact_rows, contact_lower, contact_upper: the wrench bounds on f.
        acceleration_lower, acceleration_upper: bounds on v̇ (None: none).
    """

    start_acceleration: np.ndarray
    free: np.ndarray | None
    force_map: np.ndarray | None
    force_offset: np.ndarray | None
    internal: np.ndarray | None
    support_jacobian: np.ndarray | None
    contact_rows: np.ndarray | None
    contact_lower: np.ndarray | None
    contact_upper: np.ndarray | None
    acceleration_lower: np.ndarray | None
    acceleration_upper: np.ndarray | None
    acceleration_bounded: np.ndarray | None


@dataclass
class Point:
    """A candidate (v̇, y_f) and the affine maps of the variables of the next QP into it."""

    acceleration: np.ndarray
    internal_force: np.ndarray  # y_f


@dataclass
class Rows:
    """A level's acting rows: J, J̇v, F* and each row's activation times √weight."""

    jacobian: np.ndarray
    drift: np.ndarray
    command: np.ndarray
    scale: np.ndarray
    segments: list[tuple[int, int]] = field(default_factory=list)


class QPControllerBase:
    """What both QP controllers share: the tasks, the eliminated equalities, the bounds."""

    controller: ControllerName

    def __init__(
        self,
        robot: Robot,
        levels: list[Level],
        supports: list[Task] | None = None,
        settings: ControllerSettings | None = None,
        qp_settings: QPSettings | None = None,
        joint_bounds: AccelerationBounds | None = None,
    ) -> None:
        self.robot = robot
        self.levels = levels
        self.supports = supports or []
        self.settings = settings or ControllerSettings()
        self.qp_settings = qp_settings or QPSettings()
        # The paper's controller's joint bounds (`wbcspec.bounds`), unless others are given.
        self.joint_bounds = (
            joint_bounds
            if joint_bounds is not None
            else JointBounds(robot, self.settings.control_period, self.settings.bounds)
        )
        if robot.floating and not self.supports:
            raise ValueError("a floating-base robot needs at least one support")
        self._limits = robot.torque_limits
        self._actuated = np.flatnonzero(robot.actuated)
        self._base = np.flatnonzero(~robot.actuated)
        self._support_names = tuple(task.name for task in self.supports)
        # The contact-wrench bounds and their report are the paper controller's
        # (`wbcspec.supports`): G f ≤ g per support in its sole's axes.
        self._support_split = SupportSplit.for_supports(
            robot, self.supports, self.settings, self._base, self._support_names
        )
        self._support_metric = self._support_split.metric
        # Per solve (a level of the hierarchy, or the one weighted QP): the last multipliers.
        self._warm: dict[object, np.ndarray] = {}

    @property
    def rank_midpoint(self) -> float:
        """Normalized singular value at which a direction counts as controlled."""
        return math.sqrt(10.0) * self.settings.rank_threshold

    @property
    def tasks(self) -> list[Task]:
        return [task for level in self.levels for task in level.tasks]

    def reset(self) -> None:
        for task in self.tasks + self.supports:
            task.reset()
        self._warm.clear()

    # --- the tick --------------------------------------------------------------------------

    def _problem(self, state: RobotState, evaluations: dict) -> Problem:
        n = state.nv
        lower = upper = bounded = None
        if self.joint_bounds is not None and len(self.joint_bounds.v_indices):
            indices = self.joint_bounds.v_indices
            lower, upper = np.full(n, -np.inf), np.full(n, np.inf)
            lower[indices], upper[indices] = self.joint_bounds.acceleration_bounds(state)
            bounded = np.flatnonzero(np.isfinite(lower) | np.isfinite(upper))
        if not self.supports:
            return Problem(
                np.zeros(n), None, None, None, None, None, None, None, None, lower, upper, bounded
            )
        for task in self.supports:
            evaluations[task.name] = task.evaluate(state)
        support = [evaluations[task.name] for task in self.supports]
        jacobian = np.vstack([e.jacobian for e in support])
        target = np.concatenate([e.command - e.drift for e in support])
        # v̇₀ and Z_v from one SVD of J_s (full row rank while the supports hold the base).
        left, singular, right_t = np.linalg.svd(jacobian, full_matrices=True)
        rank = int(np.count_nonzero(singular > 1e-9 * singular[0]))
        start = right_t[:rank].T @ ((left[:, :rank].T @ target) / singular[:rank])
        free = right_t[rank:].T
        # f = D u with J_bᵀ D u = A_b v̇ + h_b: P = D (J_bᵀ D)⁺ and Z_f = D null(J_bᵀ D).
        base = self._base
        metric = self._support_metric
        scaled = jacobian[:, base].T * metric
        b_left, b_singular, b_right_t = np.linalg.svd(scaled, full_matrices=True)
        b_rank = int(np.count_nonzero(b_singular > 1e-9 * b_singular[0]))
        pseudo = metric[:, None] * (
            b_right_t[:b_rank].T @ (b_left[:, :b_rank].T / b_singular[:b_rank, None])
        )
        internal = metric[:, None] * b_right_t[b_rank:].T
        mass = state.mass_matrix
        force_map = pseudo @ mass[base]
        force_offset = pseudo @ state.bias[base]
        contact, contact_upper = self._support_split.admissible(state)
        contact_lower = np.full(len(contact_upper), -np.inf)
        return Problem(
            start,
            free,
            force_map,
            force_offset,
            internal,
            jacobian,
            contact,
            contact_lower,
            contact_upper,
            lower,
            upper,
            bounded,
        )

    def _wrench(self, problem: Problem, acceleration: np.ndarray, internal: np.ndarray):
        """f at (v̇, y_f)."""
        return problem.force_map @ acceleration + problem.force_offset + problem.internal @ internal

    def _generalized_force(
        self, state: RobotState, problem: Problem, acceleration: np.ndarray, wrench
    ) -> np.ndarray:
        """Γ = A v̇ + h − J_sᵀ f: the actuators' share of the equations of motion."""
        force = state.mass_matrix @ acceleration + state.bias
        if wrench is not None:
            assert problem.support_jacobian is not None  # a wrench: the robot has supports
            force -= problem.support_jacobian.T @ wrench
        return force

    def _solve(
        self,
        key: object,
        state: RobotState,
        problem: Problem,
        point: Point,
        basis: np.ndarray | None,
        hessian: np.ndarray,
        gradient: np.ndarray,
        widen: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """One QP over a step (y, Δy_f) from ``point``: v̇ = v̇_pt + B y, y_f = y_f,pt + Δy_f.

        Args:
            key: names the solve for its warm start.
            basis: B (n x r), None for the identity.
            hessian, gradient: of ½ zᵀ H z + gᵀ z over z = (y, Δy_f) (the force part included).
            widen: the point solves a QP with these bounds: widen any bound it breaks (by the
                solver's tolerance) to it, so that staying put stays feasible.

        Returns:
            (y, Δy_f, whether an inequality is active at the solution).
        """
        size = len(gradient)
        steps = size if basis is None else basis.shape[1]
        nf = size - steps
        wrench = None
        if problem.force_map is not None:
            wrench = self._wrench(problem, point.acceleration, point.internal_force)
        torque_now = self._generalized_force(state, problem, point.acceleration, wrench)
        # The unconstrained minimizer first: when it keeps every bound it is the QP's solution,
        # and the rows below need not be built (most ticks of a file that stays inside them).
        candidate = eigenpy.LLT(hessian).solve(-gradient)
        if self._within_bounds(
            state, problem, point, basis, candidate, steps, wrench, torque_now, widen
        ):
            self._warm.pop(key, None)
            return candidate[:steps], candidate[steps:], False
        # Every bound row, as G z with lower ≤ G z ≤ upper around the point.
        acceleration_rows = self._identity_or(basis, state.nv)  # v̇ per unit y
        wrench_rows = None
        if wrench is not None:
            # A wrench: the robot has supports, and the problem their maps.
            assert problem.force_map is not None and problem.internal is not None
            assert problem.support_jacobian is not None
            wrench_rows = np.hstack([problem.force_map @ acceleration_rows, problem.internal])
        torque_rows = state.mass_matrix @ acceleration_rows
        if wrench_rows is not None and problem.support_jacobian is not None:
            torque_rows = np.hstack([torque_rows, np.zeros((state.nv, nf))])
            torque_rows -= problem.support_jacobian.T @ wrench_rows
        actuated = self._actuated
        limits = self._limits[actuated]
        rows = [torque_rows[actuated]]
        lowers = [-limits - torque_now[actuated]]
        uppers = [limits - torque_now[actuated]]
        senses = [np.full(len(actuated), INEQUALITY, dtype=np.int32)]
        if problem.contact_rows is not None:
            assert problem.contact_lower is not None and problem.contact_upper is not None
            rows.append(problem.contact_rows @ wrench_rows)
            now = problem.contact_rows @ wrench
            lowers.append(problem.contact_lower - now)
            uppers.append(problem.contact_upper - now)
            senses.append(np.full(len(now), INEQUALITY, dtype=np.int32))
        if problem.acceleration_bounded is not None:
            bounded = problem.acceleration_bounded
            assert problem.acceleration_lower is not None and problem.acceleration_upper is not None
            block = acceleration_rows[bounded]
            if nf:
                block = np.hstack([block, np.zeros((len(bounded), nf))])
            rows.append(block)
            lowers.append(problem.acceleration_lower[bounded] - point.acceleration[bounded])
            uppers.append(problem.acceleration_upper[bounded] - point.acceleration[bounded])
            # Hard, unless they contradict the torque or contact bounds (then soft).
            senses.append(np.full(len(bounded), SOFT, dtype=np.int32))
        matrix = np.vstack(rows)
        lower = np.concatenate(lowers)
        upper = np.concatenate(uppers)
        sense = np.concatenate(senses)
        if widen:
            lower = np.minimum(lower, 0.0)
            upper = np.maximum(upper, 0.0)
        # Rows the step cannot move (a bound on directions the levels above have fixed) are
        # left out: kept, their round-off can make the solver report an infeasible problem.
        movable = np.abs(matrix).max(axis=1) > MOVABLE
        if not movable.all():
            matrix, lower, upper, sense = (
                matrix[movable],
                lower[movable],
                upper[movable],
                sense[movable],
            )
        warm = self._warm.get(key)
        if warm is not None and len(warm) != len(lower):
            warm = None
        # daqp wants finite bounds: ±1e30 stands for none.
        lower = np.maximum(lower, -1e30)
        upper = np.minimum(upper, 1e30)
        softened = sense == SOFT
        hard = np.where(softened, INEQUALITY, sense).astype(np.int32)
        solution, _, exitflag, info = daqp.solve(
            hessian, gradient, matrix, upper, lower, hard, dual_start=warm
        )
        if exitflag < 0 and softened.any():
            # The joint-acceleration bounds contradict the torque or contact bounds: they give.
            solution, _, exitflag, info = daqp.solve(hessian, gradient, matrix, upper, lower, sense)
        if exitflag < 0:
            # Infeasible even so: without inequalities (the torque is clipped afterwards).
            self._warm.pop(key, None)
            factor = eigenpy.LLT(hessian)
            solution = factor.solve(-gradient)
            return solution[:steps], solution[steps:], True
        multipliers = np.asarray(info["lam"], dtype=float)
        self._warm[key] = multipliers
        active = bool(np.any(multipliers != 0.0))
        return solution[:steps], solution[steps:], active

    def _within_bounds(
        self,
        state: RobotState,
        problem: Problem,
        point: Point,
        basis: np.ndarray | None,
        step: np.ndarray,
        steps: int,
        wrench_now: np.ndarray | None,
        torque_now: np.ndarray,
        widen: bool,
    ) -> bool:
        """Whether the point moved by ``step`` keeps every bound (those the point breaks, when
        ``widen``, no further than the point does)."""
        y = step[:steps]
        acceleration = point.acceleration + (y if basis is None else basis @ y)
        wrench = None
        if wrench_now is not None:
            wrench = self._wrench(problem, acceleration, point.internal_force + step[steps:])
        torque = self._generalized_force(state, problem, acceleration, wrench)
        actuated = self._actuated
        limits = self._limits[actuated]
        checks = [(torque[actuated], torque_now[actuated], -limits, limits)]
        if wrench is not None:
            # A wrench: the robot has supports, and their wrench bounds.
            assert problem.contact_rows is not None
            assert problem.contact_lower is not None and problem.contact_upper is not None
            checks.append(
                (
                    problem.contact_rows @ wrench,
                    problem.contact_rows @ wrench_now,
                    problem.contact_lower,
                    problem.contact_upper,
                )
            )
        if problem.acceleration_bounded is not None:
            bounded = problem.acceleration_bounded
            assert problem.acceleration_lower is not None and problem.acceleration_upper is not None
            checks.append(
                (
                    acceleration[bounded],
                    point.acceleration[bounded],
                    problem.acceleration_lower[bounded],
                    problem.acceleration_upper[bounded],
                )
            )
        for value, now, lower, upper in checks:
            if widen:
                lower, upper = np.minimum(lower, now), np.maximum(upper, now)
            if np.any(value < lower) or np.any(value > upper):
                return False
        return True

    @staticmethod
    def _identity_or(basis: np.ndarray | None, n: int) -> np.ndarray:
        return np.eye(n) if basis is None else basis

    def _rows(self, level: Level, state: RobotState, evaluations: dict) -> Rows | None:
        """The level's acting rows, with each row's activation times √weight."""
        jacobians, drifts, commands, scales, segments = [], [], [], [], []
        start = 0
        for task in level.tasks:
            scheduled = task.activation(state.time)
            if scheduled <= 0.0 or task.weight <= 0.0:
                continue
            evaluation = evaluations.get(task.name)
            if evaluation is None:
                evaluation = task.evaluate(state)
                evaluations[task.name] = evaluation
            scale = np.full(len(evaluation.command), scheduled * math.sqrt(task.weight))
            jacobian, drift, command = evaluation.jacobian, evaluation.drift, evaluation.command
            if evaluation.activation is not None:
                acting = evaluation.activation > 0.0
                if not acting.any():
                    continue
                scale = scale[acting] * evaluation.activation[acting]
                jacobian, drift, command = jacobian[acting], drift[acting], command[acting]
            jacobians.append(jacobian)
            drifts.append(drift)
            commands.append(command)
            scales.append(scale)
            segments.append((start, start + len(command)))
            start += len(command)
        if not jacobians:
            return None
        return Rows(
            np.vstack(jacobians),
            np.concatenate(drifts),
            np.concatenate(commands),
            np.concatenate(scales),
            segments,
        )

    def _output(
        self,
        state: RobotState,
        problem: Problem,
        point: Point,
        diagnostics: list[LevelDiagnostics],
        evaluations: dict[str, TaskEvaluation],
        active: bool,
    ) -> ControlOutput:
        wrench = None
        if problem.force_map is not None:
            wrench = self._wrench(problem, point.acceleration, point.internal_force)
        commanded = self._generalized_force(state, problem, point.acceleration, wrench)
        commanded[self._base] = 0.0
        torque = np.minimum(np.maximum(commanded, -self._limits), self._limits)
        saturated = np.abs(torque - commanded) > SATURATION_TOLERANCE
        supports = None
        if wrench is not None:
            supports = self._support_split.report(state, wrench)
        return ControlOutput(
            torque=torque,
            commanded=commanded,
            saturated=saturated,
            levels=diagnostics,
            evaluations=evaluations,
            supports=supports,
            bounds_active=active or bool(saturated.any()),
        )

    def _support_diagnostics(self, state: RobotState, problem: Problem) -> list[LevelDiagnostics]:
        if not self.supports:
            return []
        # Supports: the problem has their Jacobian, its null space and the internal wrenches.
        assert problem.support_jacobian is not None and problem.internal is not None
        assert problem.free is not None
        dim = len(problem.support_jacobian)
        rank = state.nv - problem.free.shape[1]
        torque = self._generalized_force(
            state,
            problem,
            problem.start_acceleration,
            self._wrench(problem, problem.start_acceleration, np.zeros(problem.internal.shape[1])),
        )
        torque[self._base] = 0.0
        return [LevelDiagnostics(-1, dim, rank, dim - rank, 1.0, torque)]

    def compute(self, state: RobotState) -> ControlOutput:
        """The torques of one tick: each controller solves its own programme."""
        raise NotImplementedError


def row_normalization(rows: Rows) -> np.ndarray:
    """Per row, 1 / (RMS Euclidean norm of its behavior's Jacobian rows) [1/(m/rad) or 1]."""
    normalization = np.zeros(len(rows.command))
    for start, stop in rows.segments:
        block = rows.jacobian[start:stop]
        mean = float(np.vdot(block, block)) / (stop - start)
        if mean > 1e-24:
            normalization[start:stop] = 1.0 / math.sqrt(mean)
    return normalization


def level_rank(projected: np.ndarray, rows: Rows, cut: float) -> tuple[int, float]:
    """A level's rank in the supports' freedom (normalized singular values at or above ``cut``)
    and its smallest normalized singular value."""
    scale = rows.scale * row_normalization(rows)
    singular = np.linalg.svd(scale[:, None] * projected, compute_uv=False)
    if len(singular) == 0:
        return 0, 0.0
    count = min(len(rows.command), projected.shape[1])
    return int(np.count_nonzero(singular >= cut)), float(singular[count - 1])
