"""The prioritized whole-body torque controller of Khatib, Sentis, Park and Warren (2004).

Notation (the paper's): A joint-space inertia, b + g = h bias, Γ generalized force; for a level k
with stacked Jacobian J_k, the task-consistent Jacobian J_{k|<k} = J_k N_{<k}, its inertia
Λ_{k|<k} = (J_{k|<k} A⁻¹ J_{k|<k}ᵀ)⁻¹, and Γ_k = J_{k|<k}ᵀ Λ_{k|<k} (F*_k − ẍ⁻_k) (eqs 12-19),
where ẍ⁻_k = J_k A⁻¹ (Γ_<k − h) + J̇_k v is the acceleration the levels above already induce.

**Whitened coordinates.** With a square root W of A⁻¹ (W Wᵀ = A⁻¹) and ũ = Wᵀ Γ, joint
accelerations are v̇ = W (ũ − h̃), h̃ = Wᵀ h, and every A⁻¹-weighted operator of the formulation
becomes Euclidean: J A⁻¹ Jᵀ = J̃ J̃ᵀ with J̃ = J W, the dynamically consistent null-space
projector N becomes the orthogonal projector onto null(J̃), and J_{k|<k}ᵀ = A W Z B_kᵀ with
B_k = J̃_k Z, where Z Zᵀ is the projector onto what the levels above leave free. A level then
solves ``B_k y = F*_k − ẍ⁻_k`` in the least-squares, least-norm sense, ``Γ_k = A W Z y``. This is
exactly eq. (17)-(19) when B_k has full row rank and eqs. (21)-(26) (control along the
eigenvectors of J_{k|<k} A⁻¹ J_{k|<k}ᵀ with non-zero eigenvalues) when it does not.

**Rank decisions** are made on B̂ = S B with each behavior's rows scaled by S = √w / (RMS of
its whitened row norms), the inverse square root of the behavior's mean effective mass, so that
singular values measure geometry (how much of a behavior survives the projection) and not inertia
scale or units; the same scaling sets the weighted least-squares trade-off inside a level.
Directions whose normalized singular value σ lies below ``rank_threshold`` are
dropped, those above ten times it are kept, with a C² blend in log σ between, so a direction
that becomes uncontrollable fades out without a torque jump. The same blend, multiplied by the
activation of the rows a direction involves (a barrier's rows entering their zone), decides the
fraction c of the direction a level controls and removes from the space left to the levels
below: Z ← Z (I − V diag(s) Vᵀ) with s = 1 − √(1 − c), V the right singular vectors of B̂ (the
level's directions in whitened joint space).

**Schedule blends.** A behavior entering or leaving has a schedule activation a(t) ∈ [0, 1] (a
C² smoothstep over its blend time). Softly removing its directions as above does not blend it:
the level below sees them with singular values shrunk by √(1 − c), and, being dynamically
consistent, inverts them and keeps full authority over them until √(1 − c) σ falls into the rank
band, then loses it within a few ticks, so the behavior hardly acts during the blend and the
torque steps at its end. Following the intermediate desired values of Mansard, Khatib and
Kheddar (2009), the controller instead interpolates whole stacks:

    Γ(a) = (1 − a) Γ(stack without the behavior) + a Γ(stack with it fully active).

Both stacks share every level above the behavior's, which is computed once; the levels from the
behavior's down are computed twice, only while a blend is under way. Hence (i) the levels above
are exact in both stacks and so in the blend; (ii) the behavior itself gets
ẍ = a F* + (1 − a) ẍ_without, where ẍ_without = J A⁻¹ (Γ_without − h) + J̇ v is the acceleration
the rest of the stack would give it (Γ is affine in a at a fixed state, so is J A⁻¹ Γ); (iii)
a = 0 is the behavior's absence and a = 1 the hard hierarchy exactly; (iv) Γ is continuous in a
and in the state, since each of the two stacks is. Several behaviors blending at one tick are
decided one at a time, in priority order (2^m stacks for m of them): Γ is then the multilinear
interpolation of the stacks with each of them absent or fully active, weighted by the products
of a_i and 1 − a_i. A barrier's row in its activation ramp (`wbcspec.tasks.ACTIVATION_ZONE`, the
outer 3 % of its zone) is blended the same way, row by row: softly removed, it would be
compensated by the levels below with a torque that grows as 1/√(1 − c) (hundreds of N m on a
humanoid's waist as a joint-limit row enters). At most `MAX_BLENDS` rows and behaviors are
interpolated at one tick (2^MAX_BLENDS stacks); beyond them, the rest enter by soft removal.

A level's diagnostics during a blend (dim, rank, dropped, smallest singular value) are those of
the stack with every blending behavior fully active, i.e. the level as it will be once the
blend is over (as it was before a blend-out); its torque is its share of the blended torque, so
the levels' torques and the free-space remainder still add up to the commanded torque.

**Nearly singular directions.** A kept direction with a small σ costs a whitened force 1/σ
times its residual: a direction barely above the rank band whose target cannot be reached (a CoM
offset that, once a posture holds most joints, only the wrists and ankles can produce) would
drive light joints at thousands of rad/s² into their position and torque limits. Below
``singular_floor`` a direction is therefore commanded as if its σ were the floor: λ = σ² is
floored at floor² in the inverse, which caps the whitened force per unit residual at 1/floor,
and a fraction σ²/floor² of the direction's command is realized. Directions above the floor, the
working range of a well-posed level, are controlled exactly (ẍ = F*).

**Shortcuts.** Two cases common in practice are computed without a per-level
eigendecomposition, with exactly the torques the descent above gives (`tests/test_controller.py`
checks both against it): the leading levels that are controlled exactly (every normalized
singular value at or above the floor) are one Gram-Schmidt of their stacked rows, from one
Cholesky factorization (`_exact_leading_levels`); and a level that takes every direction left,
such as a posture below them, is one least-squares solve whose Cholesky factorization also
tests that it applies (`_fills_free_space`).

**Floating base.** Supports (feet in flat contact, or point contacts) form level 0 with zero
acceleration: every level below is then consistent with the contact constraint. The generalized
force Γ the levels produce is realized by actuator torques and contact wrenches,
Γ = Sᵀ τ + J_sᵀ f: the base rows fix f up to internal forces, which `wbcspec.supports` chooses
inside the friction, unilateral and centre-of-pressure bounds (the least-norm f whenever it is
admissible), the levels giving way from the lowest up when no admissible f realizes them; then
τ = (Γ − J_sᵀ f) on the actuated joints, and the unactuated base receives no torque.
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import eigenpy
import numpy as np

from wbcspec.bounds import BoundedHierarchy, BoundedLevel, BoundSettings, JointBounds
from wbcspec.controller_names import PAPER_CONTROLLERS, ControllerName
from wbcspec.robot import Robot
from wbcspec.state import RobotState

if TYPE_CHECKING:
    from wbcspec.qp_controllers import QPController  # which imports this module
from wbcspec.supports import (
    MIN_NORMAL_FORCE,
    Sole,
    SupportForces,
    SupportSplit,
)
from wbcspec.tasks import Task, TaskEvaluation

# Rows and behaviors interpolated at one tick at the most (the tick then costs up to 2^3 stacks
# from the first of them down); more partial activations at once enter by soft removal.
MAX_BLENDS = 3


@dataclass(frozen=True)
class ControllerSettings:
    """Numerical choices of the controller.

    Attributes:
        rank_threshold: normalized singular value below which a direction is dropped; directions
            above ten times it are fully controlled.
        null_space_damping: joint-space damping [1/s] of whatever no behavior controls (with its
            gravity compensated), so free directions neither drift nor fall.
        friction: Coulomb friction coefficient assumed at the supports (for the cone check).
        singular_floor: normalized singular value below which a direction is commanded as if
            its singular value were this one (see the module's notes).
        support_moment_arm: length ℓ [m] that trades a support's moments against its forces
            when the contact wrenches are distributed (about the sole's half width).
        soles: per support its contact (sole footprint, friction, point or flat); empty: found
            from the model's geometry (`wbcspec.supports.find_sole`), or a square sole of half
            size ``support_moment_arm`` with ``friction`` where the geometry has none.
        min_normal_force: smallest normal force [N] an admissible wrench gives a support.
        contact_bounds: keep the support wrenches admissible (friction, unilateral, centre of
            pressure, yaw; `wbcspec.supports`); False takes the least-norm split always and only
            reports where it leaves the bounds.
        control_period: the period T [s] the torque is held for (the joint bounds read one
            tick ahead).
        bounds: torque and joint bounds (`wbcspec.bounds`), always enforced.
    """

    rank_threshold: float = 1e-3
    null_space_damping: float = 10.0
    friction: float = 1.0
    singular_floor: float = 0.05
    support_moment_arm: float = 0.05
    soles: tuple[Sole, ...] = ()
    min_normal_force: float = MIN_NORMAL_FORCE
    contact_bounds: bool = True
    control_period: float = 1e-3
    bounds: BoundSettings = field(default_factory=BoundSettings)


@dataclass
class Level:
    """Behaviors that share one priority: stacked, traded off by their weights."""

    priority: int
    tasks: list[Task]

    @property
    def dim(self) -> int:
        return sum(task.dim for task in self.tasks)

    @property
    def names(self) -> list[str]:
        return [task.name for task in self.tasks]


@dataclass(slots=True)
class LevelDiagnostics:
    """What one level did at one tick.

    Attributes:
        priority: the level's priority.
        dim: acting rows (behaviors whose schedule has started, barrier rows inside their zone).
        rank: directions controlled (rank blend times barrier activation at least one half).
        dropped: directions the levels above leave no freedom for (rank blend below one half),
            whatever the rows' activation; rank + dropped < dim while a barrier is inactive.
        min_singular_value: smallest normalized singular value of the level's task-consistent
            Jacobian (0 for an empty level).
        torque: the generalized force this level contributes (n).

    While a behavior's schedule blends, dim, rank, dropped and min_singular_value describe the
    stack with it fully active, and torque is the level's share of the blended torque.
    """

    priority: int
    dim: int
    rank: int
    dropped: int
    min_singular_value: float
    torque: np.ndarray


@dataclass
class ControlOutput:
    """One controller tick.

    Attributes:
        torque: generalized force after saturation (n); zero on unactuated coordinates.
        commanded: before saturation.
        saturated: per coordinate, the torque was clipped to its actuator limit.
        levels: diagnostics, in priority order (the supports first on a floating base).
        evaluations: per behavior name, its evaluation (absent while its schedule has not begun).
        supports: expected contact wrenches on a floating base.
        bounds_active: an inequality (a torque, joint or contact bound) shaped this tick's
            torque; False means the torque is the paper's, unconstrained.
    """

    torque: np.ndarray
    commanded: np.ndarray
    saturated: np.ndarray
    levels: list[LevelDiagnostics]
    evaluations: dict[str, TaskEvaluation]
    supports: SupportForces | None = None
    bounds_active: bool = False


def symmetric_eigen(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and orthonormal eigenvectors of a symmetric matrix.

    Eigen's self-adjoint solver, through eigenpy (which Pinocchio ships): for the matrices of a
    control tick (3 to 40 rows) it costs a fraction of `numpy.linalg.eigh`, whose fixed
    overhead per call alone exceeds a 3 x 3 solve.
    """
    solver = eigenpy.SelfAdjointEigenSolver(matrix)
    return solver.eigenvalues(), solver.eigenvectors()


def symmetric_eigenvalues(matrix: np.ndarray) -> np.ndarray:
    """Eigenvalues (ascending) of a symmetric matrix, without its eigenvectors."""
    options = eigenpy.DecompositionOptions.EigenvaluesOnly
    return eigenpy.SelfAdjointEigenSolver(matrix, options).eigenvalues()


def rank_blend_eigenvalues(eigenvalues: np.ndarray, high: float) -> np.ndarray:
    """Controlled fraction of each direction from λ = σ²: 1 at λ ≥ high, 0 at λ ≤ high / 100.

    A C² smoothstep in log₁₀ σ over one decade of σ below √high, so the controlled fraction,
    and with it the torque, change continuously as a direction becomes (un)controllable.
    """
    u = 1.0 + 0.5 * np.log10(np.maximum(eigenvalues, 1e-300) / high)
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


@dataclass
class _StackedLevel:
    jacobian: np.ndarray
    drift: np.ndarray
    command: np.ndarray
    activation: np.ndarray | None
    # √weight of the level's one behavior, or per behavior with its rows' (start, stop).
    sqrt_weight: float | list[float]
    segments: list[tuple[int, int]] | None = None


@dataclass(slots=True)
class _Tick:
    """What every level of one tick shares (both branches of a blend included).

    Attributes:
        whitening: W with W Wᵀ = A⁻¹.
        bias_whitened: h̃ = Wᵀ h.
        free_target: the whitened force wanted in the space no level controls (gravity
            compensation plus joint damping), Wᵀ (h − A K_d v).
    """

    whitening: np.ndarray
    bias_whitened: np.ndarray
    free_target: np.ndarray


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
            [Level(priority=-1, tasks=self.supports)] if self.supports else []
        ) + self.levels
        threshold = self.settings.rank_threshold
        # Rank decisions on eigenvalues λ = σ² of the normalized Gram matrix.
        self._eigenvalue_band = (threshold**2, (10.0 * threshold) ** 2)
        # λ at which the blend reaches one half: σ = √10 · threshold.
        self._eigenvalue_midpoint = 10.0 * threshold**2
        self._eigenvalue_floor = self.settings.singular_floor**2
        # At and above it a direction is controlled exactly: fully (above the rank band) and
        # with no floor on its singular value.
        self._exact_eigenvalue = max(self._eigenvalue_floor, self._eigenvalue_band[1])
        self._support_names = tuple(task.name for task in self.supports)
        self._identity = np.eye(robot.nv)
        self._identity.setflags(write=False)
        # Z once a level has taken every direction.
        self._no_freedom = np.zeros_like(self._identity)
        self._no_freedom.setflags(write=False)
        self._exact_identity = self._exact_eigenvalue * self._identity
        self._unit_minus_exact_identity = self._identity - self._exact_identity
        self._support_split = SupportSplit.for_supports(
            robot,
            self.supports,
            self.settings,
            self._base,
            self._support_names,
            self.settings.contact_bounds,
        )
        self._joint_bounds = JointBounds(robot, self.settings.control_period, self.settings.bounds)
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
        return math.sqrt(self._eigenvalue_midpoint)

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
        n = state.nv
        whitening = state.whitening
        bias_whitened = whitening.T @ state.bias
        mass_whitening = state.mass_matrix @ whitening
        # Whatever no behavior controls: gravity compensated and damped in joint space.
        free_target = (
            mass_whitening.T @ (-self.settings.null_space_damping * state.v) + bias_whitened
        )
        evaluations: dict[str, TaskEvaluation] = {}
        # Per level (priority, dim, rank, dropped, smallest singular value) and its force, for
        # the diagnostics and the torques, which one product gives at the end.
        # Every level's entry is written by the descent.
        outcomes: list = [None] * len(self._all_levels)
        level_forces = np.zeros((n, len(self._all_levels)))
        tick = _Tick(whitening, bias_whitened, free_target)
        start, free, free_rank, whitened_force = 0, None, n, np.zeros(n)
        if self.controller == "dynamically_consistent":
            start, free, free_rank, whitened_force = self._exact_leading_levels(
                state, tick, evaluations, level_forces, outcomes
            )
        free_force = self._descend(
            state,
            tick,
            start,
            free,
            free_rank,
            whitened_force,
            {},
            evaluations,
            level_forces,
            outcomes,
        )
        level_torques = mass_whitening @ level_forces
        torque, commanded, supports, support_jacobian, contact_bound = self._torques(
            state,
            level_torques.sum(axis=1) + mass_whitening @ free_force,
            level_torques,
            evaluations,
        )
        whitened_total = level_forces.sum(axis=1) + free_force
        # The paper's torque stands unless it breaks a torque or joint bound (wbcspec.bounds).
        bounds_active = False
        if self.settings.bounds.enforce:
            joint_bounds = self._joint_bounds.acceleration_bounds(state)
            bounds_active = self._breaks_bounds(tick, whitened_total, commanded, joint_bounds)
        if bounds_active:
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
            LevelDiagnostics(*outcome, torque=level_torques[:, index])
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
        tick: _Tick,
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
        tick: _Tick,
        mass_whitening: np.ndarray,
        support_jacobian: np.ndarray | None,
        joint_bounds: tuple[np.ndarray, np.ndarray],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, slice]:
        """The bounds as rows over ũ: (G, l, u, the joint rows) with l ≤ G ũ ≤ u.

        Torque rows τ = T A W ũ (T the supports' least-norm split on a floating base), then the
        joint rows v̇ = W (ũ − h̃) of the bounded joints.
        """
        generalized = mass_whitening
        if support_jacobian is not None:
            generalized = self._support_torque_map(support_jacobian) @ mass_whitening
        rows = self._joint_bounds.v_indices
        joint_rows = tick.whitening[rows]
        offset = joint_rows @ tick.bias_whitened
        lower, upper = joint_bounds
        torque_lower, torque_upper = self._torque_bounds
        constraints = np.vstack([generalized[self._actuated_rows], joint_rows])
        count = len(self._actuated_rows)
        return (
            constraints,
            np.concatenate([torque_lower, lower + offset]),
            np.concatenate([torque_upper, upper + offset]),
            slice(count, count + len(rows)),
        )

    def _support_torque_map(self, support_jacobian: np.ndarray) -> np.ndarray:
        """T with τ = T Γ: Γ less the supports' least-norm share J_sᵀ f, f = K Γ_base (the split
        `wbcspec.supports` takes where it is admissible, linear in Γ)."""
        base = self._base
        metric = self._support_split.metric
        scaled = support_jacobian[:, base].T * metric
        gram = eigenpy.LLT(scaled @ scaled.T)
        share = metric[:, None] * (scaled.T @ gram.solve(np.eye(len(scaled))))
        mapping = self._identity.copy()
        mapping[:, base] -= support_jacobian.T @ share
        return mapping

    def _bounded_levels(
        self,
        state: RobotState,
        tick: _Tick,
        evaluations: dict[str, TaskEvaluation],
        whitened_total: np.ndarray,
    ) -> list[BoundedLevel | None]:
        """Every level's acting rows, normalized as the paper's B̂, with its target and its rows'
        activations (schedule times barrier ramp), for the bounded solve."""
        consistent = self.controller == "dynamically_consistent"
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
            whitened = jacobian @ tick.whitening
            segments, start = [], 0
            for _, _, acting, _ in parts:
                count = int(np.count_nonzero(acting))
                segments.append((start, start + count))
                start += count
            stacked = _StackedLevel(
                jacobian,
                np.concatenate([e.drift[acting] for _, e, acting, _ in parts]),
                np.concatenate([e.command[acting] for _, e, acting, _ in parts]),
                None,
                [math.sqrt(task.weight) for task, *_ in parts],
                segments,
            )
            # A per-row scale: the level was stacked with its behaviors' segments.
            scale = cast(np.ndarray, self._row_scale(whitened, stacked))
            rows = scale[:, None] * whitened
            if consistent or index == 0:
                target = scale * (stacked.command + whitened @ tick.bias_whitened - stacked.drift)
            else:
                # Eq. (28): the acceleration the paper's own torque gives the level.
                target = rows @ whitened_total
            weights = np.concatenate([w for *_, w in parts])
            levels.append(BoundedLevel(rows, target, weights))
        return levels

    def _exact_leading_levels(
        self,
        state: RobotState,
        tick: _Tick,
        evaluations: dict[str, TaskEvaluation],
        level_forces: np.ndarray,
        outcomes: list,
    ) -> tuple[int, np.ndarray | None, int, np.ndarray]:
        """The leading levels that are controlled exactly, solved together.

        While every level is controlled exactly (each normalized singular value of its
        task-consistent Jacobian at or above ``singular_floor`` and above the rank band, no
        barrier row or schedule partial), the hierarchy is Gram-Schmidt on the stacked normalized
        rows B̂ = [B̂_1; B̂_2; …] in priority order. With the Cholesky factor L of B̂ B̂ᵀ, the rows
        of Q = L⁻¹ B̂ are, level by level, the orthonormal directions each level adds to those
        above; the block L_kk gives
        the level's task-consistent Gram matrix, B̂_k Z_k B̂_kᵀ = L_kk L_kkᵀ (a Schur complement),
        whose eigenvalues decide it; and with t_k = Ŝ_k (F*_k + J̃_k h̃ − J̇_k v), the force of
        level k is Q_kᵀ (L⁻¹ t)_k, which compensates the acceleration the levels above induce in
        it (eq. 19) since B̂_k Q_jᵀ = 0 for j below k. The space left is Z = I − Qᵀ Q. This is what
        `_descend` computes level by level, in a handful of products instead of two dozen per
        level.

        Returns:
            (levels done, Z or None, its rank, Wᵀ Γ of the levels done) to continue the descent
            from; (0, None, n, 0) when the first level is not exact.
        """
        n = state.nv
        # The levels with rows, and their indices; an empty level on the way is done as it is.
        stacks: list[_StackedLevel] = []
        indices: list[int] = []
        rows = 0
        for index, level in enumerate(self._all_levels):
            stacked, blending = self._stack(level, state, evaluations, {})
            if stacked is None and blending is None:
                outcomes[index] = (level.priority, 0, 0, 0, 0.0)
                continue
            if blending is not None or stacked is None or stacked.activation is not None:
                break
            rows += len(stacked.command)
            if rows > n:
                break
            stacks.append(stacked)
            indices.append(index)
        nothing = (0, None, n, np.zeros(n))
        if not stacks:
            return nothing
        whitened_jacobian = (
            stacks[0].jacobian if len(stacks) == 1 else np.vstack([s.jacobian for s in stacks])
        ) @ tick.whitening
        row_scales: list[float] = []
        starts, start = [], 0
        for stacked in stacks:
            stop = start + len(stacked.command)
            scale = self._row_scale(whitened_jacobian[start:stop], stacked)
            if isinstance(scale, np.ndarray):  # per row: the level's behaviors have segments
                row_scales += scale.tolist()
            else:
                row_scales += [scale] * (stop - start)
            starts.append(start)
            start = stop
        scale = np.array(row_scales)
        normalized = scale[:, None] * whitened_jacobian
        gram = normalized @ normalized.T
        factor = eigenpy.LLT(gram)
        # A singular level (a duplicate behavior, a zero weight) fails the whole factorization;
        # the levels above it may still be exact, so levels are dropped from the end until the
        # rest factorizes (the leading block of a Cholesky factor is the leading block's factor).
        while factor.info() != eigenpy.ComputationInfo.Success and len(stacks) > 1:
            rows = starts.pop()
            stacks.pop()
            indices.pop()
            factor = eigenpy.LLT(gram[:rows, :rows])
        if factor.info() != eigenpy.ComputationInfo.Success:
            return nothing
        lower = factor.matrixL()
        smallest = []
        for index, begin in enumerate(starts):
            end = begin + len(stacks[index].command)
            block = lower[begin:end, begin:end]
            eigenvalues = symmetric_eigenvalues(block @ block.T)
            if eigenvalues[0] < self._exact_eigenvalue:
                break
            smallest.append(math.sqrt(eigenvalues[0]))
        done = len(smallest)
        if done == 0:
            return nothing
        if done < len(stacks):
            rows = starts[done]
            del stacks[done:], starts[done:], indices[done:]
            lower = lower[:rows, :rows]
            factor = eigenpy.LLT(gram[:rows, :rows])
        rows = starts[-1] + len(stacks[-1].command)
        normalized, scale = normalized[:rows], scale[:rows]
        whitened_jacobian = whitened_jacobian[:rows]
        # L⁻¹ = (L⁻ᵀ)ᵀ, and L⁻ᵀ = (L Lᵀ)⁻¹ L.
        inverse_lower = factor.solve(lower).T
        directions = inverse_lower @ normalized
        command = np.concatenate([s.command for s in stacks])
        drift = np.concatenate([s.drift for s in stacks])
        target = scale * (command + whitened_jacobian @ tick.bias_whitened - drift)
        # Column i: the force along direction i; the levels' forces sum their own directions.
        contributions = directions.T * (inverse_lower @ target)
        forces = np.add.reduceat(contributions, starts, axis=1)
        level_forces[:, indices] = forces
        for index, stacked, singular_value in zip(indices, stacks, smallest, strict=True):
            dim = len(stacked.command)
            outcomes[index] = (self._all_levels[index].priority, dim, dim, 0, singular_value)
        free = self._identity - directions.T @ directions
        # The descent goes on from the first level not done (empty levels after it included).
        return indices[-1] + 1, free, n - len(directions), forces.sum(axis=1)

    def _descend(
        self,
        state: RobotState,
        tick: _Tick,
        start: int,
        free: np.ndarray | None,
        free_rank: int | None,
        whitened_force: np.ndarray,
        choices: dict[str | tuple[str, int], bool],
        evaluations: dict[str, TaskEvaluation],
        level_forces: np.ndarray,
        outcomes: list,
    ) -> np.ndarray:
        """The levels from `start` down; returns the whitened force of what no level controls.

        The levels' own forces are written into `level_forces`: the whole stack's whitened force
        Wᵀ Γ is their sum plus the returned one.

        Args:
            tick: what every level of this tick shares.
            start: index of the first level (in `_all_levels`) to evaluate.
            free: Z, square root of the projector onto what the levels above leave (whitened);
                None stands for the identity before the first level.
            free_rank: while every level above controls its directions fully, Z is the
                orthogonal projector onto what they leave, and this is its rank; None once a
                level has controlled a direction in part.
            whitened_force: Wᵀ Γ_<start, the force of the levels above.
            choices: behaviors whose schedule is partial, decided: True fully active, False
                absent.
            level_forces: per level its whitened force (n x levels), written from `start` on.
            outcomes: per level its diagnostics but the torque (`_outcome`), written from
                `start` on.
        """
        consistent = self.controller == "dynamically_consistent"
        whitening, bias_whitened = tick.whitening, tick.bias_whitened
        for index in range(start, len(self._all_levels)):
            level = self._all_levels[index]
            stacked, blending = self._stack(level, state, evaluations, choices)
            if blending is not None:
                # Γ(a) = (1 − a) Γ(stack without the behavior) + a Γ(stack with it fully
                # active); the levels above are common to both and already computed.
                name, activation = blending
                # The absent branch works on copies: the present one writes the stack's own.
                absent_forces = level_forces.copy()
                remainders = [
                    self._descend(
                        state,
                        tick,
                        index,
                        free,
                        free_rank,
                        whitened_force,
                        {**choices, name: present},
                        evaluations,
                        forces,
                        branch_outcomes,
                    )
                    for present, forces, branch_outcomes in (
                        (False, absent_forces, list(outcomes)),
                        (True, level_forces, outcomes),
                    )
                ]
                level_forces[:, index:] *= activation
                level_forces[:, index:] += (1.0 - activation) * absent_forces[:, index:]
                return activation * remainders[1] + (1.0 - activation) * remainders[0]
            if stacked is None:
                outcomes[index] = (level.priority, 0, 0, 0, 0.0)
                level_forces[:, index] = 0.0
                continue
            dim = len(stacked.command)
            if free_rank == 0:
                # The levels above have taken every direction.
                outcomes[index] = (level.priority, dim, 0, dim, 0.0)
                level_forces[:, index] = 0.0
                continue
            whitened_jacobian = stacked.jacobian @ whitening
            scale = self._row_scale(whitened_jacobian, stacked)
            scaled_jacobian = (
                scale * whitened_jacobian
                if stacked.segments is None
                else cast(np.ndarray, scale)[:, None] * whitened_jacobian
            )
            projected = scaled_jacobian if free is None else scaled_jacobian @ free
            compensated = consistent or index == 0
            if compensated:
                # The acceleration the levels above and the bias already produce in this level,
                # and Ŝ (F* − ẍ⁻), what is left for the level to add.
                induced = whitened_jacobian @ (whitened_force - bias_whitened) + stacked.drift
                target = scale * (stacked.command - induced)
            if free_rank is not None and dim > free_rank and stacked.activation is None:
                normal = self._fills_free_space(projected, free)
                if normal is not None:
                    if compensated:
                        level_force = normal.solve(projected.T @ target)
                    else:
                        level_force = self._eq28_force(
                            stacked,
                            scale,
                            scaled_jacobian,
                            projected,
                            whitened_jacobian,
                            bias_whitened,
                        )
                    whitened_force = whitened_force + level_force
                    level_forces[:, index] = level_force
                    outcomes[index] = (level.priority, dim, free_rank, dim - free_rank, 0.0)
                    free, free_rank = self._no_freedom, 0
                    continue
            eigenvalues, eigenvectors = symmetric_eigen(projected @ projected.T)
            kept = self._kept_directions(eigenvalues, eigenvectors, stacked)
            if kept is None:
                outcomes[index] = self._outcome(level, dim, eigenvalues, None)
                level_forces[:, index] = 0.0
                continue
            eigenvalues_kept, vectors, controlled, inverse = kept
            fully_controlled = controlled is None
            # Orthonormal directions of the level in the free space: B̂ᵀ u_i / σ_i.
            sigma = np.sqrt(eigenvalues_kept)
            basis = projected.T @ (vectors / sigma)
            if compensated:
                # Along each direction: c_i σ_i / max(σ_i², floor²) times its residual.
                level_force = basis @ ((sigma * inverse) * (vectors.T @ target))
            else:
                level_force = self._eq28_force(
                    stacked, scale, scaled_jacobian, projected, whitened_jacobian, bias_whitened
                )
            # An orthogonal projector Z leaves the directions it spans unchanged (Z B̂ᵀ = B̂ᵀ); a Z
            # that a level before has controlled in part does not.
            projector = free is None or free_rank is not None
            if not projector:
                level_force = free @ level_force
            # The directions this level controls leave the free space, as far as it controls
            # them: Z ← Z (I − V diag(s) Vᵀ).
            if fully_controlled:
                taken = basis
                if free_rank is not None:
                    free_rank -= len(sigma)
            else:
                taken = basis * (1.0 - np.sqrt(np.maximum(1.0 - controlled, 0.0)))
                free_rank = None
            if not projector:
                taken = free @ taken
            free = (self._identity if free is None else free) - taken @ basis.T
            # A new array: a blend evaluates the levels below twice from the same force above.
            whitened_force = whitened_force + level_force
            level_forces[:, index] = level_force
            outcomes[index] = self._outcome(level, dim, eigenvalues, controlled)
        if free_rank == 0:
            return np.zeros(len(whitened_force))
        remainder = tick.free_target - whitened_force
        return remainder if free is None else free @ (free.T @ remainder)

    @staticmethod
    def _row_scale(whitened_jacobian: np.ndarray, stacked: _StackedLevel) -> np.ndarray | float:
        """S: per behavior, √weight over the RMS whitened norm of its rows (a scalar for a level
        of one behavior).

        The RMS row norm is the inverse square root of the behavior's mean effective mass, so
        every behavior enters its level at unit scale whatever its units and inertia, while its
        own rows keep their relative metric (a posture's mean-square joint error).
        """
        rows = len(whitened_jacobian)
        if stacked.segments is None:
            mean = float(np.vdot(whitened_jacobian, whitened_jacobian)) / rows
            # Weights only trade behaviors off inside a level: a lone behavior is at unit scale.
            active = cast(float, stacked.sqrt_weight) > 0.0 and mean > 1e-24
            return 1.0 / math.sqrt(mean) if active else 0.0
        # Relative weights, so that a common factor changes neither ranks nor torques.
        sqrt_weights = cast(list[float], stacked.sqrt_weight)  # one per segment
        largest = max(sqrt_weights)
        scale = np.zeros(rows)
        for sqrt_weight, (start, stop) in zip(sqrt_weights, stacked.segments, strict=True):
            block = whitened_jacobian[start:stop]
            mean = float(np.vdot(block, block)) / (stop - start)
            if sqrt_weight > 0.0 and mean > 1e-24:
                scale[start:stop] = sqrt_weight / largest / math.sqrt(mean)
        return scale

    def _kept_directions(
        self, eigenvalues: np.ndarray, eigenvectors: np.ndarray, stacked: _StackedLevel
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | float] | None:
        """A level's directions above the rank band's low end, and how much of each to invert.

        Args:
            eigenvalues, eigenvectors: of the level's normalized Gram matrix, ascending.

        Returns:
            None when no direction is kept; else the kept eigenvalues λ and eigenvectors, their
            controlled fractions c (None: all fully controlled) and c / max(λ, floor²), the
            blended, floored inverse of each.
        """
        low, high = self._eigenvalue_band
        # Ascending eigenvalues: the dropped directions come first.
        first = 0 if eigenvalues[0] > low else int(np.searchsorted(eigenvalues, low, "right"))
        if first == len(eigenvalues):
            return None
        kept, vectors = eigenvalues[first:], eigenvectors[:, first:]
        controlled = self._controlled_fraction(kept, high, vectors, stacked)
        floor = self._eigenvalue_floor
        if controlled is None and kept[0] >= floor:
            return kept, vectors, None, 1.0 / kept
        inverse = 1.0 / np.maximum(kept, floor)
        return kept, vectors, controlled, inverse if controlled is None else controlled * inverse

    @staticmethod
    def _controlled_fraction(
        eigenvalues: np.ndarray, high: float, vectors: np.ndarray, stacked: _StackedLevel
    ) -> np.ndarray | None:
        """Per kept direction: its rank blend times the activation of the rows it involves.

        None when every direction is fully controlled (all above the rank band, no activation).
        """
        full_rank = eigenvalues[0] >= high
        if stacked.activation is None:
            return None if full_rank else rank_blend_eigenvalues(eigenvalues, high)
        involvement = (vectors * vectors).T @ stacked.activation
        return involvement if full_rank else rank_blend_eigenvalues(eigenvalues, high) * involvement

    def _outcome(
        self, level: Level, dim: int, eigenvalues: np.ndarray, controlled: np.ndarray | None
    ) -> tuple[int, int, int, int, float]:
        """A level's (priority, dim, rank, dropped, smallest singular value) for its diagnostics.

        Args:
            eigenvalues: of the level's normalized Gram matrix, ascending.
            controlled: per kept direction its controlled fraction; None when every kept
                direction (eigenvalue above the band's low end) is fully controlled.
        """
        # Ascending eigenvalues: counts above a value are one bisection (of a short list).
        values = eigenvalues.tolist()
        count = len(values)
        if controlled is None:
            rank = count - bisect.bisect_right(values, self._eigenvalue_band[0])
        else:
            rank = int(np.count_nonzero(controlled >= 0.5))
        # Uncontrollable directions are decided by the rank blend alone: a barrier outside its
        # zone is inactive, not shadowed.
        controllable = count - bisect.bisect_left(values, self._eigenvalue_midpoint)
        smallest = math.sqrt(max(values[0], 0.0)) if count else 0.0
        return level.priority, dim, rank, dim - controllable, smallest

    def _fills_free_space(self, projected: np.ndarray, free: np.ndarray | None):
        """The LLT factor of B̂ᵀ B̂ + (I − Z) when the level controls all of the free space.

        With Z the orthogonal projector onto the free space and B̂ = Ŝ J̃ Z, a level whose
        normalized singular values on range(Z) all reach the exact range (``singular_floor``,
        and above the rank band) is controlled exactly in every free direction: its least-norm
        least-squares solution is (B̂ᵀ B̂ + (I − Z))⁻¹ B̂ᵀ r, since B̂ᵀ B̂ acts on range(Z) and I − Z
        on the rest. This is what the eigendecomposition of B̂ B̂ᵀ gives, without the
        decomposition (the largest cost of a posture level). The test is one Cholesky
        factorization: with λ_e the square of that singular value, B̂ᵀ B̂ + (I − Z) − λ_e I is
        positive definite exactly when every singular value on range(Z) exceeds √λ_e (the
        settings keep λ_e below 1, the eigenvalue of I − Z on the rest; were it not, the test
        would fail and the level be decomposed as any other).

        Returns:
            The factorization (an `eigenpy.LLT`), or None when a free direction is weak or
            uncontrollable.
        """
        normal = projected.T @ projected
        # B̂ᵀ B̂ + (I − Z) − λ_e I, and the same without the shift.
        shifted = (
            normal - self._exact_identity
            if free is None
            else normal + (self._unit_minus_exact_identity - free)
        )
        if eigenpy.LLT(shifted).info() != eigenpy.ComputationInfo.Success:
            return None
        return eigenpy.LLT(shifted + self._exact_identity)

    def _stack(
        self,
        level: Level,
        state: RobotState,
        evaluations: dict[str, TaskEvaluation],
        choices: dict[str | tuple[str, int], bool],
    ) -> tuple[_StackedLevel | None, tuple[str | tuple[str, int], float] | None]:
        """Evaluate the level's active behaviors and stack their acting rows.

        Rows whose activation is zero (a barrier's rows outside their zone) are left out before
        the level is decomposed: kept in, they would mix into the eigenvectors of the acting rows
        and dilute the control of those.

        Args:
            evaluations: per behavior its evaluation at this tick, filled on first use (a blend
                stacks a level more than once).
            choices: behaviors whose schedule is partial, decided: True fully active, False
                absent.

        Returns:
            The stacked rows (None for no acting row) and None; or None and (name, activation)
            of the first behavior whose schedule activation lies strictly between 0 and 1 and is
            not in `choices`: the stack must then be evaluated without and with it.
        """
        rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]] = []
        time = state.time
        for task in level.tasks:
            scheduled = task.activation(time)
            if scheduled <= 0.0:
                continue
            name = task.name
            # A partial schedule is blended (decided absent or fully active in `choices`), or,
            # beyond `MAX_BLENDS`, enters by soft removal at its activation.
            soft_schedule = 1.0
            if scheduled < 1.0:
                choice = choices.get(name)
                if choice is None and len(choices) < MAX_BLENDS:
                    return None, (name, scheduled)
                if choice is False:
                    continue
                if choice is None:
                    soft_schedule = scheduled
            evaluation = evaluations.get(name)
            if evaluation is None:
                evaluation = task.evaluate(state)
                evaluations[name] = evaluation
            jacobian, drift, command = evaluation.jacobian, evaluation.drift, evaluation.command
            activation = evaluation.activation
            if activation is not None:
                activation, blending = self._decide_rows(name, activation, choices)
                if blending is not None:
                    return None, blending
            if soft_schedule < 1.0:
                activation = soft_schedule * (
                    np.ones(len(command)) if activation is None else activation
                )
            if activation is not None:
                acting = activation > 0.0
                if not acting.any():
                    continue
                if not acting.all():
                    jacobian, drift, command = jacobian[acting], drift[acting], command[acting]
                    activation = activation[acting]
                    if activation.min() >= 1.0:
                        # Every acting row fully active: as a behavior with no partial rows.
                        activation = None
            rows.append((math.sqrt(task.weight), jacobian, drift, command, activation))
        if not rows:
            return None, None
        if len(rows) == 1:
            sqrt_weight, jacobian, drift, command, activation = rows[0]
            return _StackedLevel(jacobian, drift, command, activation, sqrt_weight), None
        activation = None
        if any(row[4] is not None for row in rows):
            activation = np.concatenate(
                [np.ones(len(row[3])) if row[4] is None else row[4] for row in rows]
            )
        segments, start = [], 0
        for row in rows:
            segments.append((start, start + len(row[3])))
            start += len(row[3])
        stacked = _StackedLevel(
            np.vstack([row[1] for row in rows]),
            np.concatenate([row[2] for row in rows]),
            np.concatenate([row[3] for row in rows]),
            activation,
            [row[0] for row in rows],
            segments,
        )
        return stacked, None

    @staticmethod
    def _decide_rows(
        name: str, activation: np.ndarray, choices: dict
    ) -> tuple[np.ndarray | None, tuple[tuple[str, int], float] | None]:
        """A barrier's rows in their activation ramp, as decided in `choices`.

        Returns the rows' activations with decided rows at 0 (absent) or 1 (fully active),
        None when every row is then fully active; or, for the first undecided ramping row while
        fewer than `MAX_BLENDS` have been decided, ((name, row), its activation) to blend.
        """
        ramping = np.flatnonzero((activation > 0.0) & (activation < 1.0))
        if len(ramping) == 0:
            return (None if activation.min() >= 1.0 else activation), None
        activation = activation.copy()
        for row in ramping.tolist():
            choice = choices.get((name, row))
            if choice is None:
                if len(choices) < MAX_BLENDS:
                    return None, ((name, row), float(activation[row]))
                continue
            activation[row] = 1.0 if choice else 0.0
        return (None if activation.min() >= 1.0 else activation), None

    def _eq28_force(
        self,
        stacked: _StackedLevel,
        scale: np.ndarray | float,
        scaled_jacobian: np.ndarray,
        projected: np.ndarray,
        whitened_jacobian: np.ndarray,
        bias_whitened: np.ndarray,
    ) -> np.ndarray:
        """Eq. (28): Γ = J_{k|<k}ᵀ (Λ_k F*_k + μ_k + p_k), with the level's own inertia Λ_k.

        In whitened coordinates Λ_k (F* + J A⁻¹ h − J̇ v) becomes S (Ĵ Ĵᵀ)⁺ S (…) with the
        unprojected scaled Jacobian Ĵ, and J_{k|<k}ᵀ = A W Z B̂ᵀ S⁻¹.
        """
        kept = self._kept_directions(*symmetric_eigen(scaled_jacobian @ scaled_jacobian.T), stacked)
        if kept is None:
            return np.zeros(projected.shape[1])
        _, vectors, _, inverse = kept
        own = scale * (stacked.command + whitened_jacobian @ bias_whitened - stacked.drift)
        return projected.T @ (vectors @ (inverse * (vectors.T @ own)))


@dataclass
class Stack:
    """A compiled behavior stack: the robot, its state and the controller driving it."""

    robot: Robot
    controller: PrioritizedController | QPController
    state: RobotState = field(init=False)

    def __post_init__(self) -> None:
        self.state = RobotState(self.robot)

    def tick(self, q: np.ndarray, v: np.ndarray, time: float) -> ControlOutput:
        """Update the state at (q, v, time) and compute the torque."""
        self.state.update(q, v, time)
        return self.controller.compute(self.state)
