"""The field's two QP formulations of prioritized whole-body control, beside the paper's.

Both solve, every tick, for the joint accelerations v̇ (n), the actuator torques τ and the
contact wrenches f (per support [force; moment], or a force for a point contact, in world axes
at the support frame) of

    A v̇ + h = Sᵀ τ + J_sᵀ f          (equations of motion; S selects the actuated coordinates)
    J_s v̇ + J̇_s v = F*_s             (the supports; F*_s is the supports' command, zero
                                       acceleration plus the stiffness that holds each sole where
                                       it stood, as for the paper's controller)

under the bounds: |τ_i| ≤ τ_max,i; per support the admissible wrenches of `wbcspec.supports`
(in the sole's axes a friction pyramid inside the cone, a least normal force, the centre of
pressure inside the sole, a bounded yaw moment: the rows G f ≤ g the paper's controller keeps
its own split in); and the joint-acceleration bounds of `wbcspec.bounds.JointBounds`, the
paper's controller's (each limited joint kept inside its range less a margin and below its
speed limit, read as v̇ bounds one control period ahead; hard, made soft only on a tick where
they contradict the others). Behaviors are acceleration tasks, J_k v̇ + J̇_k v = F*_k.

**The equalities are eliminated**, not handed to the solver: the actuated rows of the equations
of motion give τ = (A v̇ + h − J_sᵀ f)_act; the supports leave v̇ = v̇₀ + Z_v y with v̇₀ their
least-norm solution and Z_v an orthonormal basis of null(J_s); the base rows
J_{s,b}ᵀ f = A_b v̇ + h_b leave f = P (A_b v̇ + h_b) + Z_f y_f, P the least-norm solution in the
metric ‖force‖² + ‖moment‖²/ℓ² of the paper's controller and Z_f its internal wrenches. Every QP
is then over (y, y_f) with inequality rows only, and every solution satisfies the equalities
exactly (on a fixed base, v̇₀ = 0, Z_v = I and there is no f).

**`weighted_qp`** (the formulation of TSID and mc_rtc) is one QP:

    min  Σ_k Σ_{b ∈ level k} w_b ‖a_b (J_b v̇ + J̇_b v − F*_b)‖²  +  ε ‖v̇ + K_d v‖²  +  ε_f ‖y_f‖²

with w_b = weight_b · ρ^(−k), k the level's place in priority order (0 for the most important)
and ρ = `QPSettings.level_weight_ratio` (100: weights 1, 10⁻², 10⁻⁴, …), a_b the behavior's
activation per row (a barrier's zone, a schedule's blend), in the behaviors' own units (m/s²,
rad/s²: no normalization, as those tools do). The regularization ε, `regularization` times the
least level weight ρ^(1−L) so that it outweighs no behavior, damps what no behavior uses,
towards the v̇ = −K_d v the paper's controller gives its free space.
Priorities are soft: every behavior gives way to every other by its weight ratio, a level above
is disturbed by a conflicting level below in proportion to ρ^(−1), and nothing is dynamically
consistent; with one behavior and no active bound it is exact inverse dynamics (J v̇ + J̇ v = F*
up to the regularization, a relative 10⁻⁴ / σ² along a direction of singular value σ). The Hessian's conditioning grows as ρ^(L−1) / ε: a file of six levels
spans 10¹⁴, about what double precision and the solver still take.

**`hierarchical_qp`** (Escande, Mansard and Wieber 2014; OpenSoT, the stack of tasks) is one QP
per level, in priority order, over what the levels above leave:

    min_y  ½ ‖S_k (J_k (v̇_<k + Z_k y) + J̇_k v − F*_k)‖²_floored  +  ½ ε_f ‖y_f‖²

with S_k per behavior √weight · activation over the RMS Euclidean norm of its Jacobian's rows
(so that singular values measure geometry, as in the paper's controller, but in the Euclidean
metric of v̇ instead of A⁻¹), and "floored": with M = S_k J_k Z_k = U Σ Vᵀ the Hessian is
V diag(max(σᵢ², floor²)) Vᵀ (`ControllerSettings.singular_floor`; directions M does not see get a
tiny δ that keeps them still), so that without an active bound the level's step is the paper's
floored least-squares inverse V diag(σ / max(σ², floor²)) Uᵀ r. The level then keeps its optimal
residual: the directions with σ at or above the rank midpoint (√10 ·
`ControllerSettings.rank_threshold`) leave the free space, Z_{k+1} = Z_k V_rest, so no level
below can change the accelerations of those directions (to the solver's tolerance). What is left
after the last level is steered, in one more QP, towards v̇ = −K_d v. The hierarchy is strict;
the levels' accelerations are those of the paper's controller wherever both are exact (at the
acceleration level a strict hierarchy of exact levels is dynamically consistent in any metric);
the metric decides only how the leftover freedom is used (Euclidean here, A⁻¹ in the paper's
controller) and how a level trades off behaviors and weak directions. Entering rows (a
barrier's ramp, a schedule's blend) are scaled by their activation and leave the free space
once their scaled singular value crosses the rank midpoint: a hard switch for the levels below,
as in the formulation's own implementations (the paper's controller interpolates whole stacks
instead).

Each QP first tries its unconstrained minimizer (one Cholesky solve): when it keeps every bound
it is the solution. Otherwise the bound rows are projected into the QP's freedom and `daqp` (a
dual active-set solver made for small dense and hierarchical QPs) solves it, warm-started from
the previous tick's multipliers of the same constraint rows (per level for the hierarchy). Each level's bounds are widened where the point found above sits outside them by the
solver's tolerance, so that staying put is always feasible below; a QP infeasible even so (the
bounds contradict the supports) is solved without its inequalities and the torque clipped.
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
_INEQUALITY = 0
_SOFT = 8
# A bound row whose largest coefficient lies below this [N m, N or 1 per unit step] is one the
# step cannot move.
_MOVABLE = 1e-10
# A commanded torque beyond its limit by more than this [N m] (the solver's tolerance) counts
# as saturated.
_SATURATION_TOLERANCE = 1e-6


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
class _Problem:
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
class _Point:
    """A candidate (v̇, y_f) and the affine maps of the variables of the next QP into it."""

    acceleration: np.ndarray
    internal_force: np.ndarray  # y_f


@dataclass
class _Rows:
    """A level's acting rows: J, J̇v, F* and each row's activation times √weight."""

    jacobian: np.ndarray
    drift: np.ndarray
    command: np.ndarray
    scale: np.ndarray
    segments: list[tuple[int, int]] = field(default_factory=list)


class _QPController:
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

    def _problem(self, state: RobotState, evaluations: dict) -> _Problem:
        n = state.nv
        lower = upper = bounded = None
        if self.joint_bounds is not None and len(self.joint_bounds.v_indices):
            indices = self.joint_bounds.v_indices
            lower, upper = np.full(n, -np.inf), np.full(n, np.inf)
            lower[indices], upper[indices] = self.joint_bounds.acceleration_bounds(state)
            bounded = np.flatnonzero(np.isfinite(lower) | np.isfinite(upper))
        if not self.supports:
            return _Problem(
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
        return _Problem(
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

    def _wrench(self, problem: _Problem, acceleration: np.ndarray, internal: np.ndarray):
        """f at (v̇, y_f)."""
        return problem.force_map @ acceleration + problem.force_offset + problem.internal @ internal

    def _generalized_force(
        self, state: RobotState, problem: _Problem, acceleration: np.ndarray, wrench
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
        problem: _Problem,
        point: _Point,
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
        senses = [np.full(len(actuated), _INEQUALITY, dtype=np.int32)]
        if problem.contact_rows is not None:
            assert problem.contact_lower is not None and problem.contact_upper is not None
            rows.append(problem.contact_rows @ wrench_rows)
            now = problem.contact_rows @ wrench
            lowers.append(problem.contact_lower - now)
            uppers.append(problem.contact_upper - now)
            senses.append(np.full(len(now), _INEQUALITY, dtype=np.int32))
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
            senses.append(np.full(len(bounded), _SOFT, dtype=np.int32))
        matrix = np.vstack(rows)
        lower = np.concatenate(lowers)
        upper = np.concatenate(uppers)
        sense = np.concatenate(senses)
        if widen:
            lower = np.minimum(lower, 0.0)
            upper = np.maximum(upper, 0.0)
        # Rows the step cannot move (a bound on directions the levels above have fixed) are
        # left out: kept, their round-off can make the solver report an infeasible problem.
        movable = np.abs(matrix).max(axis=1) > _MOVABLE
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
        softened = sense == _SOFT
        hard = np.where(softened, _INEQUALITY, sense).astype(np.int32)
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
        problem: _Problem,
        point: _Point,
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

    def _rows(self, level: Level, state: RobotState, evaluations: dict) -> _Rows | None:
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
        return _Rows(
            np.vstack(jacobians),
            np.concatenate(drifts),
            np.concatenate(commands),
            np.concatenate(scales),
            segments,
        )

    def _output(
        self,
        state: RobotState,
        problem: _Problem,
        point: _Point,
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
        saturated = np.abs(torque - commanded) > _SATURATION_TOLERANCE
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

    def _support_diagnostics(self, state: RobotState, problem: _Problem) -> list[LevelDiagnostics]:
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


class WeightedQPController(_QPController):
    """`weighted_qp`: one weighted least-squares QP per tick (see the module's notes)."""

    controller: ControllerName = "weighted_qp"

    def compute(self, state: RobotState) -> ControlOutput:
        evaluations: dict[str, TaskEvaluation] = {}
        problem = self._problem(state, evaluations)
        basis = problem.free
        steps = state.nv if basis is None else basis.shape[1]
        nf = 0 if problem.internal is None else problem.internal.shape[1]
        start = problem.start_acceleration
        ratio = self.qp_settings.level_weight_ratio
        # ε below the least level weight, so that it never outweighs a behavior.
        epsilon = self.qp_settings.regularization * ratio ** (1 - max(len(self.levels), 1))
        # Σ w ‖M y − r‖² + ε ‖y − y_free‖², as stacked rows √w M and √w r.
        stacked, targets, level_rows = [], [], []
        for index, level in enumerate(self.levels):
            rows = self._rows(level, state, evaluations)
            if rows is None:
                level_rows.append(None)
                continue
            scale = rows.scale * ratio ** (-0.5 * index)
            projected = rows.jacobian if basis is None else rows.jacobian @ basis
            residual = rows.command - rows.drift - rows.jacobian @ start
            stacked.append(scale[:, None] * projected)
            targets.append(scale * residual)
            level_rows.append((rows, projected))
        free_target = -self.settings.null_space_damping * state.v - start
        free_target = free_target if basis is None else basis.T @ free_target
        hessian = np.zeros((steps + nf, steps + nf))
        gradient = np.zeros(steps + nf)
        if stacked:
            matrix = np.vstack(stacked)
            target = np.concatenate(targets)
            hessian[:steps, :steps] = matrix.T @ matrix
            gradient[:steps] = -(matrix.T @ target)
        hessian[:steps, :steps] += epsilon * np.eye(steps)
        gradient[:steps] -= epsilon * free_target
        if nf:
            hessian[steps:, steps:] = self.qp_settings.force_regularization * np.eye(nf)
        point = _Point(start, np.zeros(nf))
        step, internal, active = self._solve(
            "weighted", state, problem, point, basis, hessian, gradient
        )
        acceleration = start + (step if basis is None else basis @ step)
        point = _Point(acceleration, internal)
        diagnostics = self._support_diagnostics(state, problem)
        # A level's torque: its share of the unconstrained optimum, which is linear in the
        # levels' targets (the bounds do not split by level).
        factor = eigenpy.LLT(hessian[:steps, :steps])
        acceleration_map = self._identity_or(basis, state.nv)
        for index, (level, entry) in enumerate(zip(self.levels, level_rows, strict=True)):
            if entry is None:
                diagnostics.append(
                    LevelDiagnostics(level.priority, 0, 0, 0, 0.0, np.zeros(state.nv))
                )
                continue
            rows, projected = entry
            dim = len(rows.command)
            scale = rows.scale * ratio ** (-0.5 * index)
            residual = rows.command - rows.drift - rows.jacobian @ start
            share = factor.solve(projected.T @ (scale**2 * residual))
            torque = state.mass_matrix @ (acceleration_map @ share)
            rank, smallest = _rank(projected, rows, self.rank_midpoint)
            diagnostics.append(
                LevelDiagnostics(level.priority, dim, rank, dim - rank, smallest, torque)
            )
        return self._output(state, problem, point, diagnostics, evaluations, active)


class HierarchicalQPController(_QPController):
    """`hierarchical_qp`: one QP per level, each keeping the levels above (see the module)."""

    controller: ControllerName = "hierarchical_qp"

    def compute(self, state: RobotState) -> ControlOutput:
        evaluations: dict[str, TaskEvaluation] = {}
        problem = self._problem(state, evaluations)
        n = state.nv
        basis = problem.free if problem.free is not None else np.eye(n)
        nf = 0 if problem.internal is None else problem.internal.shape[1]
        point = _Point(problem.start_acceleration, np.zeros(nf))
        floor_squared = self.settings.singular_floor**2
        cut = self.rank_midpoint
        stillness = self.qp_settings.stillness
        force_weight = self.qp_settings.force_regularization
        diagnostics = self._support_diagnostics(state, problem)
        active = False
        previous = self._torque(state, problem, point)
        # Whether the point is a solution of the bounds (the supports' least-norm start is not).
        solved = False
        for index, level in enumerate(self.levels):
            rows = self._rows(level, state, evaluations) if basis.shape[1] else None
            if rows is None:
                dim = 0 if basis.shape[1] else sum(t.dim for t in level.tasks)
                diagnostics.append(LevelDiagnostics(level.priority, dim, 0, dim, 0.0, np.zeros(n)))
                continue
            normalization = _row_normalization(rows)
            scale = rows.scale * normalization
            matrix = scale[:, None] * (rows.jacobian @ basis)
            residual = scale * (rows.command - rows.drift - rows.jacobian @ point.acceleration)
            steps = basis.shape[1]
            _, singular, right_t = np.linalg.svd(matrix, full_matrices=True)
            curvature = np.full(steps, stillness)
            curvature[: len(singular)] = np.maximum(singular**2, floor_squared)
            # A level whose rows do not see a direction at all leaves it still.
            seen = np.zeros(steps, dtype=bool)
            seen[: len(singular)] = singular > 1e-12
            curvature[~seen] = stillness
            hessian = np.zeros((steps + nf, steps + nf))
            hessian[:steps, :steps] = (right_t.T * curvature) @ right_t
            gradient = np.zeros(steps + nf)
            gradient[:steps] = -(matrix.T @ residual)
            if nf:
                hessian[steps:, steps:] = force_weight * np.eye(nf)
                gradient[steps:] = force_weight * point.internal_force
            step, internal, level_active = self._solve(
                ("level", index), state, problem, point, basis, hessian, gradient, solved
            )
            solved = True
            active |= level_active
            point = _Point(point.acceleration + basis @ step, point.internal_force + internal)
            kept = int(np.count_nonzero(singular >= cut))
            dim = len(rows.command)
            torque = self._torque(state, problem, point)
            smallest = float(singular[min(dim, steps) - 1]) if min(dim, steps) else 0.0
            diagnostics.append(
                LevelDiagnostics(level.priority, dim, kept, dim - kept, smallest, torque - previous)
            )
            previous = torque
            # The level keeps its residual: its controlled directions leave the free space.
            basis = basis @ right_t[kept:].T
        if basis.shape[1]:
            # What no level controls: towards v̇ = −K_d v, Euclidean in v̇.
            steps = basis.shape[1]
            target = -self.settings.null_space_damping * state.v - point.acceleration
            hessian = np.zeros((steps + nf, steps + nf))
            hessian[:steps, :steps] = np.eye(steps)
            gradient = np.zeros(steps + nf)
            gradient[:steps] = -(basis.T @ target)
            if nf:
                hessian[steps:, steps:] = force_weight * np.eye(nf)
                gradient[steps:] = force_weight * point.internal_force
            step, internal, free_active = self._solve(
                "free", state, problem, point, basis, hessian, gradient, solved
            )
            active |= free_active
            point = _Point(point.acceleration + basis @ step, point.internal_force + internal)
        return self._output(state, problem, point, diagnostics, evaluations, active)

    def _torque(self, state: RobotState, problem: _Problem, point: _Point) -> np.ndarray:
        wrench = None
        if problem.force_map is not None:
            wrench = self._wrench(problem, point.acceleration, point.internal_force)
        torque = self._generalized_force(state, problem, point.acceleration, wrench)
        torque[self._base] = 0.0
        return torque


def _row_normalization(rows: _Rows) -> np.ndarray:
    """Per row, 1 / (RMS Euclidean norm of its behavior's Jacobian rows) [1/(m/rad) or 1]."""
    normalization = np.zeros(len(rows.command))
    for start, stop in rows.segments:
        block = rows.jacobian[start:stop]
        mean = float(np.vdot(block, block)) / (stop - start)
        if mean > 1e-24:
            normalization[start:stop] = 1.0 / math.sqrt(mean)
    return normalization


def _rank(projected: np.ndarray, rows: _Rows, cut: float) -> tuple[int, float]:
    """A level's rank in the supports' freedom (normalized singular values at or above ``cut``)
    and its smallest normalized singular value."""
    scale = rows.scale * _row_normalization(rows)
    singular = np.linalg.svd(scale[:, None] * projected, compute_uv=False)
    if len(singular) == 0:
        return 0, 0.0
    count = min(len(rows.command), projected.shape[1])
    return int(np.count_nonzero(singular >= cut)), float(singular[count - 1])


# Either QP controller (for annotations).
QPController = _QPController

QP_CONTROLLERS: dict[str, type[_QPController]] = {
    "weighted_qp": WeightedQPController,
    "hierarchical_qp": HierarchicalQPController,
}
