"""The prioritized whole-body torque controller of Khatib, Sentis, Park and Warren (2004).

Notation (the paper's): A joint-space inertia, b + g = h bias, Γ generalized force; for a level k
with stacked Jacobian J_k, the task-consistent Jacobian J_{k|<k} = J_k N_{<k}, its inertia
Λ_{k|<k} = (J_{k|<k} A⁻¹ J_{k|<k}ᵀ)⁻¹, and Γ_k = J_{k|<k}ᵀ Λ_{k|<k} (F*_k − ẍ⁻_k) (eqs 12-19),
where ẍ⁻_k = J_k A⁻¹ (Γ_<k − h) + J̇_k v is the acceleration the levels above already induce.
The levels are descended in whitened coordinates (`wbcspec.control.kernels`, whose notes give
the derivation, the rank decisions and the shortcuts), blending what enters or leaves
(`wbcspec.control.descent`), each level following the law of one of the paper's two controllers
(`wbcspec.control.strategies`). This module turns the levels' forces into torques, under the
supports and the bounds.

**Floating base.** Supports (feet in flat contact, or point contacts) form level 0 with zero
acceleration: every level below is then consistent with the contact constraint. The generalized
force Γ the levels produce is realized by actuator torques and contact wrenches,
Γ = Sᵀ τ + J_sᵀ f: the base rows fix f up to internal forces, which `wbcspec.control.supports`
chooses inside the friction, unilateral and centre-of-pressure bounds (the least-norm f whenever
it is admissible), the levels giving way from the lowest up when no admissible f realizes them;
then τ = (Γ − J_sᵀ f) on the actuated joints, and the unactuated base receives no torque.

**Bounds.** The paper's torque stands unless it breaks a torque or joint bound; then the
bounded hierarchy of `wbcspec.control.bounds` is solved over the same levels.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import eigenpy
import numpy as np

from wbcspec.control.bounds import BoundedHierarchy, BoundedLevel, JointBounds
from wbcspec.control.descent import Hierarchy, Tick
from wbcspec.control.interface import ControllerSettings, ControlOutput, Level, LevelDiagnostics
from wbcspec.control.kernels import eigenvalue_band
from wbcspec.control.stacking import StackedLevel, behavior_segments
from wbcspec.control.strategies import WhitenedLevel, paper_controller
from wbcspec.control.supports import SupportForces, SupportSplit
from wbcspec.controller_names import PAPER_CONTROLLERS, ControllerName
from wbcspec.core import DEFAULT_CORE, CoreName
from wbcspec.robot import Robot
from wbcspec.state import RobotState
from wbcspec.tasks import Task, TaskEvaluation

if TYPE_CHECKING:
    from wbcspec.qp_controllers import QPController  # which imports this package


class PrioritizedController:
    """Prioritized operational space control for any number of levels.

    Args:
        robot: the robot.
        levels: behaviors grouped by priority, most important first.
        controller: "dynamically_consistent" (eqs 17-26) or "non_dynamically_consistent"
            (eq 28: the same projection, each level's own unprojected inertia, no compensation of
            the acceleration induced by the levels above).
        supports: tasks holding the supports (floating base), controlled as level 0.
        settings: numerical settings.
    """

    def __init__(
        self,
        robot: Robot,
        levels: list[Level],
        controller: ControllerName = "dynamically_consistent",
        supports: list[Task] | None = None,
        settings: ControllerSettings | None = None,
    ) -> None:
        if controller not in PAPER_CONTROLLERS:
            valid = ", ".join(PAPER_CONTROLLERS)
            raise ValueError(f"unknown controller '{controller}' (valid: {valid})")
        self.robot = robot
        self.levels = levels
        self.controller: ControllerName = controller
        self.supports = supports or []
        self.settings = settings or ControllerSettings()
        if robot.floating and not self.supports:
            raise ValueError("a floating-base robot needs at least one support")
        self._limits = robot.torque_limits
        self._lower_limits = -self._limits
        self._actuated = robot.actuated
        unactuated = np.flatnonzero(~self._actuated)
        # The floating base's coordinates come first: a slice reads them without copying.
        contiguous = len(unactuated) and unactuated[-1] - unactuated[0] + 1 == len(unactuated)
        self._base = (
            slice(int(unactuated[0]), int(unactuated[-1]) + 1) if contiguous else unactuated
        )
        self._all_levels = (
            [Level(priority=-1, tasks=self.supports, rows_scaled_alone=True)]
            if self.supports
            else []
        ) + self.levels
        self._paper = paper_controller(
            controller,
            eigenvalue_band(self.settings.rank_threshold),
            self.settings.singular_floor**2,
        )
        self._hierarchy = Hierarchy(self._all_levels, self._paper, self.settings, robot.nv)
        self._support_names = tuple(task.name for task in self.supports)
        self._identity = self._hierarchy.identity
        # The force of a level that adds none, read-only, shared by every tick.
        self._zero = np.zeros(robot.nv)
        self._zero.setflags(write=False)
        self._support_split = SupportSplit.for_supports(
            robot,
            self.supports,
            self.settings,
            self._base,
            self._support_names,
            self.settings.contact_bounds,
        )
        self._joint_bounds = JointBounds(
            robot, self.settings.control_period, self.settings.bounds, self.settings.core
        )
        # The compiled core's joint bounds and the check against them in one call, the joints'
        # constant arrays held by it (`wbcspec._core.BoundsCheck`); None: the numpy reference's
        # two steps (`_breaks_bounds`).
        self._bounds_check = (
            self._joint_bounds.compiled_check(self._limits)
            if self.settings.core == "compiled"
            else None
        )
        self._bounded = BoundedHierarchy(
            self.settings.bounds,
            self.rank_midpoint,
            self.settings.singular_floor,
            self.settings.rank_threshold,
        )
        actuated_rows = np.flatnonzero(self._actuated)
        self._actuated_rows = actuated_rows
        self._torque_bounds = (-self._limits[actuated_rows], self._limits[actuated_rows])
        self._saturation_tolerance = 1e-9 * (self._limits + 1.0)

    def _level_jacobians(self, evaluations: dict[str, TaskEvaluation]) -> list[np.ndarray | None]:
        """Per level (the supports first) the stacked Jacobian of its evaluated behaviors, None
        for a level with none (for the supports' giving way, `wbcspec.supports`)."""
        jacobians = []
        for level in self._all_levels:
            rows = [
                evaluations[task.name].jacobian for task in level.tasks if task.name in evaluations
            ]
            jacobians.append(np.vstack(rows) if rows else None)
        return jacobians

    @property
    def rank_midpoint(self) -> float:
        """Normalized singular value at which a direction is half controlled (√10 times
        ``rank_threshold``): the line between controllable and uncontrollable directions."""
        return math.sqrt(self._hierarchy.eigenvalue_midpoint)

    @property
    def tasks(self) -> list[Task]:
        return [task for level in self.levels for task in level.tasks]

    def reset(self) -> None:
        for level in self._all_levels:
            for task in level.tasks:
                task.reset()

    def compute(self, state: RobotState) -> ControlOutput:
        """The torque at an updated state (pure computation: no I/O, no simulator).

        Args:
            state: robot state after `RobotState.update`.
        """
        mass_whitening = state.mass_whitening  # A W = L, the whitening's by-product
        evaluations: dict[str, TaskEvaluation] = {}
        # The descent sets the tick's h̃ and free target.
        tick = Tick(state, state.whitening, self._zero, self._zero, evaluations, self._zero)
        descent = self._hierarchy.solve(tick)
        outcomes = descent.outcomes
        level_torques = descent.level_torques
        torque, commanded, supports, support_jacobian, contact_bound = self._torques(
            state, descent.generalized, level_torques, evaluations
        )
        whitened_total = descent.whitened_total
        # The paper's torque stands unless it breaks a torque or joint bound (wbcspec.bounds).
        bounds_active = False
        joint_bounds = None
        if self.settings.bounds.enforce:
            if self._bounds_check is not None:
                bounds_active = self._bounds_check.breaks(
                    state.q,
                    state.v,
                    state.mass_matrix,
                    state.bias,
                    commanded,
                    tick.whitening,
                    whitened_total,
                    tick.bias_whitened,
                )
            else:
                joint_bounds = self._joint_bounds.acceleration_bounds(state)
                bounds_active = self._breaks_bounds(tick, whitened_total, commanded, joint_bounds)
        if bounds_active:
            if joint_bounds is None:
                joint_bounds = self._joint_bounds.acceleration_bounds(state)
            result = self._bounded.solve(
                whitened_total,
                self._bounded_levels(state, tick, evaluations, whitened_total),
                *self._bound_rows(state, tick, mass_whitening, support_jacobian, joint_bounds),
            )
            level_torques = mass_whitening @ result.level_forces
            torque, commanded, supports, _, contact_bound = self._torques(
                state,
                level_torques.sum(axis=1) + mass_whitening @ result.free_force,
                level_torques,
                evaluations,
            )
        diagnostics = [
            LevelDiagnostics(
                outcome.priority,
                outcome.dim,
                outcome.rank,
                outcome.dropped,
                outcome.min_singular_value,
                torque=level_torques[:, index],
            )
            for index, outcome in enumerate(outcomes)
        ]
        # The bounded solve meets the torque limits to its tolerance: clipping that rounding off
        # is no saturation.
        saturated = np.abs(torque - commanded) > self._saturation_tolerance
        return ControlOutput(
            torque=torque,
            commanded=commanded,
            saturated=saturated,
            levels=diagnostics,
            evaluations=evaluations,
            supports=supports,
            bounds_active=bounds_active or contact_bound,
            stacks=descent.stacks,
        )

    def _torques(
        self,
        state: RobotState,
        generalized: np.ndarray,
        level_torques: np.ndarray,
        evaluations: dict[str, TaskEvaluation],
    ) -> tuple[np.ndarray, np.ndarray, SupportForces | None, np.ndarray | None, bool]:
        """Actuator torques of a generalized force: (clipped, commanded, supports, J_s, whether
        a contact bound shaped the wrenches).

        On a floating base the supports carry their share of Γ (`wbcspec.supports`, which adds
        to the levels' columns of `level_torques` what they give way where no admissible wrench
        realizes them);
        the unactuated base gets no torque.
        """
        supports = None
        support_jacobian = None
        contact_bound = False
        if self.supports:
            support_jacobian = np.vstack(
                [evaluations[task.name].jacobian for task in self.supports]
            )
            generalized, supports, contact_bound = self._support_split.split(
                state,
                support_jacobian,
                generalized,
                level_torques,
                functools.partial(self._level_jacobians, evaluations),
            )
        commanded = generalized
        commanded[self._base] = 0.0
        # np.minimum/np.maximum: np.clip's dispatch costs several times more on a short vector.
        torque = np.minimum(np.maximum(commanded, self._lower_limits), self._limits)
        return torque, commanded, supports, support_jacobian, contact_bound

    def _breaks_bounds(
        self,
        tick: Tick,
        whitened_total: np.ndarray,
        commanded: np.ndarray,
        joint_bounds: tuple[np.ndarray, np.ndarray],
    ) -> bool:
        """Whether the paper's torque leaves a torque limit or a joint's acceleration bound."""
        # A relative tolerance: a torque at its limit to rounding is not past it.
        slack = 1e-9 * self._limits
        if np.any(commanded > self._limits + slack) or np.any(commanded < -self._limits - slack):
            return True
        rows = self._joint_bounds.v_indices
        if not len(rows):
            return False
        acceleration = tick.whitening[rows] @ (whitened_total - tick.bias_whitened)
        lower, upper = joint_bounds
        return bool(np.any(acceleration > upper) or np.any(acceleration < lower))

    def _bound_rows(
        self,
        state: RobotState,
        tick: Tick,
        mass_whitening: np.ndarray,
        support_jacobian: np.ndarray | None,
        joint_bounds: tuple[np.ndarray, np.ndarray],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, slice]:
        """The bounds as rows over ũ: (G, l, u, the soft rows) with l ≤ G ũ ≤ u.

        Torque rows τ = T A W ũ (T the supports' least-norm split on a floating base), then the
        joint rows v̇ = W (ũ − h̃) of the bounded joints, then on a floating base with contact
        bounds the supports' rows G_c K (A W ũ)_base ≤ g_c: the least-norm wrench f = K Γ_base
        admissible. Without them the torque rows would bound the least-norm split's torque while
        the supports, finding that wrench inadmissible, realize another split, whose torque may
        break the limits again (and be clipped). The joint and contact rows are the soft ones
        (step 1 of `BoundedHierarchy.solve` may widen them where they cannot all hold).
        """
        generalized = mass_whitening
        contact_rows = np.zeros((0, len(mass_whitening)))
        contact_limits = np.zeros(0)
        if support_jacobian is not None:
            mapping, share = self._support_torque_map(support_jacobian)
            generalized = mapping @ mass_whitening
            if self._support_split.bounded:
                bounds, contact_limits = self._support_split.admissible(state)
                contact_rows = (bounds @ share) @ mass_whitening[self._base]
        rows = self._joint_bounds.v_indices
        joint_rows = tick.whitening[rows]
        offset = joint_rows @ tick.bias_whitened
        lower, upper = joint_bounds
        torque_lower, torque_upper = self._torque_bounds
        constraints = np.vstack([generalized[self._actuated_rows], joint_rows, contact_rows])
        count = len(self._actuated_rows)
        return (
            constraints,
            np.concatenate([torque_lower, lower + offset, np.full(len(contact_limits), -1e30)]),
            np.concatenate([torque_upper, upper + offset, contact_limits]),
            slice(count, count + len(rows) + len(contact_limits)),
        )

    def _support_torque_map(self, support_jacobian: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T, K): τ = T Γ is Γ less the supports' least-norm share J_sᵀ f, f = K Γ_base (the
        split `wbcspec.supports` takes where it is admissible, linear in Γ)."""
        base = self._base
        metric = self._support_split.metric
        scaled = support_jacobian[:, base].T * metric
        gram = eigenpy.LLT(scaled @ scaled.T)
        share = metric[:, None] * (scaled.T @ gram.solve(np.eye(len(scaled))))
        mapping = self._identity.copy()
        mapping[:, base] -= support_jacobian.T @ share
        return mapping, share

    def _bounded_levels(
        self,
        state: RobotState,
        tick: Tick,
        evaluations: dict[str, TaskEvaluation],
        whitened_total: np.ndarray,
    ) -> list[BoundedLevel | None]:
        """Every level's acting rows, normalized as the paper's B̂, with its target and its rows'
        activations (schedule times barrier ramp), for the bounded solve."""
        time = state.time
        levels: list[BoundedLevel | None] = []
        for index, level in enumerate(self._all_levels):
            parts = []
            for task in level.tasks:
                scheduled = task.activation(time)
                if scheduled <= 0.0:
                    continue
                evaluation = evaluations.get(task.name)
                if evaluation is None:
                    evaluation = task.evaluate(state)
                    evaluations[task.name] = evaluation
                weights = np.full(len(evaluation.command), scheduled)
                if evaluation.activation is not None:
                    weights = weights * evaluation.activation
                acting = weights > 0.0
                if not acting.any():
                    continue
                parts.append((task, evaluation, acting, weights[acting]))
            if not parts:
                levels.append(None)
                continue
            jacobian = np.vstack([e.jacobian[acting] for _, e, acting, _ in parts])
            counts = [int(np.count_nonzero(acting)) for _, _, acting, _ in parts]
            sqrt_weights = [math.sqrt(task.weight) for task, *_ in parts]
            segments, sqrt_weights = behavior_segments(
                counts, sqrt_weights, level.rows_scaled_alone
            )
            stacked = StackedLevel(
                jacobian,
                np.concatenate([e.drift[acting] for _, e, acting, _ in parts]),
                np.concatenate([e.command[acting] for _, e, acting, _ in parts]),
                None,
                sqrt_weights,
                segments,
            )
            # Per-row scales: the level was stacked with its behaviors' segments.
            whitened = WhitenedLevel.of(stacked, tick.whitening)
            rows = whitened.scaled_jacobian
            target = self._paper.law(index).bounded_target(
                whitened, rows, whitened_total, tick.bias_whitened
            )
            weights = np.concatenate([w for *_, w in parts])
            levels.append(BoundedLevel(rows, target, weights))
        return levels


@dataclass
class Stack:
    """A compiled behavior stack: the robot, its state and the controller driving it."""

    robot: Robot
    controller: PrioritizedController | QPController
    state: RobotState = field(init=False)

    def __post_init__(self) -> None:
        # The state's whitening in the controller's core (a QP controller's: the default).
        core: CoreName = getattr(getattr(self.controller, "settings", None), "core", DEFAULT_CORE)
        self.state = RobotState(self.robot, core=core)

    def tick(self, q: np.ndarray, v: np.ndarray, time: float) -> ControlOutput:
        """Update the state at (q, v, time) and compute the torque."""
        self.state.update(q, v, time)
        return self.controller.compute(self.state)
