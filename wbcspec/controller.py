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
rows' activations (schedules, barrier zones), decides how much of each direction a level removes
from the space left to the levels below.

**Nearly singular directions.** A kept direction with a small σ costs a whitened force 1/σ
times its residual: a direction barely above the rank band whose target cannot be reached (a CoM
offset that, once a posture holds most joints, only the wrists and ankles can produce) would
drive light joints at thousands of rad/s² into their position and torque limits. Below
``singular_floor`` a direction is therefore commanded as if its σ were the floor: λ = σ² is
floored at floor² in the inverse, which caps the whitened force per unit residual at 1/floor,
and a fraction σ²/floor² of the direction's command is realized. Directions above the floor, the
working range of a well-posed level, are controlled exactly (ẍ = F*).

**Floating base.** Supports (feet in flat contact) form level 0 with zero acceleration: every
level below is then consistent with the contact constraint. The generalized force Γ the levels
produce is realized by actuator torques and contact wrenches, Γ = Sᵀ τ + J_sᵀ f: the base rows
fix f up to internal forces (the least-norm f is taken, its moments measured against a sole's half
width), and τ = (Γ − J_sᵀ f) on the actuated joints; the unactuated base receives no torque.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import eigenpy
import numpy as np

from wbcspec.robot import Robot
from wbcspec.state import RobotState
from wbcspec.tasks import Task, TaskEvaluation

ControllerName = Literal["dynamically_consistent", "non_dynamically_consistent"]
CONTROLLERS: tuple[ControllerName, ...] = ("dynamically_consistent", "non_dynamically_consistent")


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
    """

    rank_threshold: float = 1e-3
    null_space_damping: float = 10.0
    friction: float = 1.0
    singular_floor: float = 0.05
    support_moment_arm: float = 0.05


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


@dataclass
class LevelDiagnostics:
    """What one level did at one tick.

    Attributes:
        priority: the level's priority.
        dim: acting rows (behaviors whose schedule has started, barrier rows inside their zone).
        rank: directions controlled (rank blend times activation at least one half).
        dropped: directions the levels above leave no freedom for (rank blend below one half),
            whatever the rows' activation; rank + dropped < dim while a barrier is inactive.
        min_singular_value: smallest normalized singular value of the level's task-consistent
            Jacobian (0 for an empty level).
        torque: the generalized force this level contributes (n).
    """

    priority: int
    dim: int
    rank: int
    dropped: int
    min_singular_value: float
    torque: np.ndarray


@dataclass
class SupportForces:
    """Contact wrenches the controller expects at the supports, and their feasibility.

    Attributes:
        wrenches: per support [force; torque] in world axes at the support frame [N, N m].
        friction_ratio: per support ‖f_tangential‖ / (μ f_normal) (> 1 leaves the cone).
        unilateral_violation: per support, the normal force pulls on the floor.
    """

    wrenches: np.ndarray
    friction_ratio: np.ndarray
    unilateral_violation: np.ndarray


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
    """

    torque: np.ndarray
    commanded: np.ndarray
    saturated: np.ndarray
    levels: list[LevelDiagnostics]
    evaluations: dict[str, TaskEvaluation]
    supports: SupportForces | None = None


def symmetric_eigen(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and orthonormal eigenvectors of a symmetric matrix.

    Eigen's self-adjoint solver, through eigenpy (which Pinocchio ships): for the matrices of a
    control tick (3 to 40 rows) it costs a fraction of `numpy.linalg.eigh`, whose fixed
    overhead per call alone exceeds a 3 x 3 solve.
    """
    solver = eigenpy.SelfAdjointEigenSolver(matrix)
    return solver.eigenvalues(), solver.eigenvectors()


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
    sqrt_weight: np.ndarray | float
    segments: tuple[np.ndarray, np.ndarray] | None = None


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
        if controller not in CONTROLLERS:
            raise ValueError(f"unknown controller '{controller}' (valid: {', '.join(CONTROLLERS)})")
        self.robot = robot
        self.levels = levels
        self.controller = controller
        self.supports = supports or []
        self.settings = settings or ControllerSettings()
        if robot.floating and not self.supports:
            raise ValueError("a floating-base robot needs at least one support")
        self._limits = robot.torque_limits
        self._actuated = robot.actuated
        self._all_levels = (
            [Level(priority=-1, tasks=self.supports)] if self.supports else []
        ) + self.levels
        threshold = self.settings.rank_threshold
        # Rank decisions on eigenvalues λ = σ² of the normalized Gram matrix.
        self._eigenvalue_band = (threshold**2, (10.0 * threshold) ** 2)
        # λ at which the blend reaches one half: σ = √10 · threshold.
        self._eigenvalue_midpoint = 10.0 * threshold**2
        self._eigenvalue_floor = self.settings.singular_floor**2
        arm = self.settings.support_moment_arm
        self._support_metric = np.concatenate(
            [np.array([1.0, 1.0, 1.0, arm, arm, arm])[: task.dim] for task in self.supports]
            or [np.zeros(0)]
        )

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
        # free: square root of the projector onto what the levels above leave (whitened); None
        # stands for the identity before the first level.
        free = None
        whitened_force = np.zeros(n)
        consistent = self.controller == "dynamically_consistent"
        low, high = self._eigenvalue_band
        evaluations: dict[str, TaskEvaluation] = {}
        # Per level (level, stacked rows, eigenvalues, controlled fractions) and its force, for
        # the diagnostics and the torques, which one product gives at the end.
        outcomes: list[tuple[Level, _StackedLevel | None, np.ndarray, np.ndarray]] = []
        level_forces = np.zeros((n, len(self._all_levels)))
        for index, level in enumerate(self._all_levels):
            stacked = self._stack(level, state, evaluations)
            if stacked is None:
                outcomes.append((level, None, np.zeros(0), np.zeros(0)))
                continue
            whitened_jacobian = stacked.jacobian @ whitening
            scale = self._row_scale(whitened_jacobian, stacked)
            scaled_jacobian = (
                scale * whitened_jacobian
                if stacked.segments is None
                else scale[:, None] * whitened_jacobian
            )
            projected = scaled_jacobian if free is None else scaled_jacobian @ free
            eigenvalues, eigenvectors = symmetric_eigen(projected @ projected.T)
            # Ascending eigenvalues: the dropped directions come first.
            first_kept = (
                0 if eigenvalues[0] > low else int(np.searchsorted(eigenvalues, low, "right"))
            )
            if first_kept == len(eigenvalues):
                outcomes.append((level, stacked, eigenvalues, np.zeros(0)))
                continue
            eigenvalues_kept = eigenvalues[first_kept:]
            vectors = eigenvectors[:, first_kept:]
            controlled = self._controlled_fraction(eigenvalues_kept, high, vectors, stacked)
            fully_controlled = controlled is None
            if consistent or index == 0:
                # The acceleration the levels above and the bias already produce in this level.
                induced = whitened_jacobian @ (whitened_force - bias_whitened) + stacked.drift
                residual = scale * (stacked.command - induced)
                coefficients = vectors.T @ residual
                coefficients *= (1.0 if fully_controlled else controlled) / np.maximum(
                    eigenvalues_kept, self._eigenvalue_floor
                )
                level_force = projected.T @ (vectors @ coefficients)
            else:
                level_force = self._eq28_force(
                    stacked, scale, scaled_jacobian, projected, whitened_jacobian, bias_whitened
                )
            if free is not None:
                level_force = free @ level_force
            # The directions this level controls leave the free space, as far as it controls them.
            basis = projected.T @ (vectors / np.sqrt(eigenvalues_kept))
            if fully_controlled:
                shrunk = basis
            else:
                shrunk = basis * (1.0 - np.sqrt(np.maximum(1.0 - controlled, 0.0)))
            taken = shrunk if free is None else free @ shrunk
            free = (np.eye(n) if free is None else free) - taken @ basis.T
            whitened_force += level_force
            level_forces[:, index] = level_force
            outcomes.append((level, stacked, eigenvalues, controlled))
        mass_whitening = state.mass_matrix @ whitening
        level_torques = mass_whitening @ level_forces
        diagnostics = [
            self._diagnostics(level, stacked, eigenvalues, controlled, level_torques[:, index])
            for index, (level, stacked, eigenvalues, controlled) in enumerate(outcomes)
        ]
        total = level_torques.sum(axis=1)
        # Whatever no behavior controls: gravity compensated and damped in joint space.
        desired = mass_whitening.T @ (-self.settings.null_space_damping * state.v)
        remainder = desired + bias_whitened - whitened_force
        free_force = remainder if free is None else free @ (free.T @ remainder)
        total += mass_whitening @ free_force
        supports = None
        if self.supports:
            total, supports = self._realize_with_supports(outcomes[0][1].jacobian, total)
        commanded = total
        commanded[~self._actuated] = 0.0
        # np.minimum/np.maximum: np.clip's dispatch costs several times more on a short vector.
        torque = np.minimum(np.maximum(commanded, -self._limits), self._limits)
        saturated = torque != commanded
        return ControlOutput(
            torque=torque,
            commanded=commanded,
            saturated=saturated,
            levels=diagnostics,
            evaluations=evaluations,
            supports=supports,
        )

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
            active = stacked.sqrt_weight > 0.0 and mean > 1e-24
            return 1.0 / math.sqrt(mean) if active else 0.0
        squared = (whitened_jacobian * whitened_jacobian).sum(axis=1)
        starts, counts = stacked.segments
        mean = np.add.reduceat(squared, starts) / counts
        # Relative weights, so that a common factor changes neither ranks nor torques.
        largest = np.max(stacked.sqrt_weight)
        relative = stacked.sqrt_weight / largest if largest > 0.0 else stacked.sqrt_weight
        factor = np.divide(relative, np.sqrt(mean), out=np.zeros(len(mean)), where=mean > 1e-24)
        return np.repeat(factor, counts)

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

    def _diagnostics(
        self,
        level: Level,
        stacked: _StackedLevel | None,
        eigenvalues: np.ndarray,
        controlled: np.ndarray | None,
        torque: np.ndarray,
    ) -> LevelDiagnostics:
        """``controlled`` None: every kept direction (eigenvalue above the band's low end) is
        fully controlled."""
        if stacked is None:
            return LevelDiagnostics(level.priority, 0, 0, 0, 0.0, torque)
        dim = len(stacked.command)
        count = len(eigenvalues)
        # Eigenvalues are ascending: counts above a value are one search.
        if controlled is None:
            rank = count - int(np.searchsorted(eigenvalues, self._eigenvalue_band[0], "right"))
        else:
            rank = int(np.count_nonzero(controlled >= 0.5))
        # Uncontrollable directions are decided by the rank blend alone: a barrier outside its
        # zone is inactive, not shadowed.
        controllable = count - int(np.searchsorted(eigenvalues, self._eigenvalue_midpoint))
        smallest = math.sqrt(max(float(eigenvalues[0]), 0.0)) if count else 0.0
        return LevelDiagnostics(level.priority, dim, rank, dim - controllable, smallest, torque)

    def _stack(
        self, level: Level, state: RobotState, evaluations: dict[str, TaskEvaluation]
    ) -> _StackedLevel | None:
        """Evaluate the level's active behaviors and stack their acting rows.

        Rows whose activation is zero (a barrier's rows outside their zone) are left out before
        the level is decomposed: kept in, they would mix into the eigenvectors of the acting rows
        and dilute the control of those.
        """
        rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]] = []
        time = state.time
        for task in level.tasks:
            if task.activation(time) <= 0.0:
                continue
            evaluation = task.evaluate(state)
            evaluations[task.name] = evaluation
            jacobian, drift, command = evaluation.jacobian, evaluation.drift, evaluation.command
            activation = evaluation.activation
            if activation is not None and np.ndim(activation) > 0:
                acting = activation > 0.0
                if not acting.any():
                    continue
                if not acting.all():
                    jacobian, drift, command = jacobian[acting], drift[acting], command[acting]
                    activation = activation[acting]
            elif activation is not None:
                activation = np.full(len(command), activation)
            rows.append((math.sqrt(task.weight), jacobian, drift, command, activation))
        if not rows:
            return None
        if len(rows) == 1:
            sqrt_weight, jacobian, drift, command, activation = rows[0]
            return _StackedLevel(jacobian, drift, command, activation, sqrt_weight)
        activation = None
        if any(row[4] is not None for row in rows):
            activation = np.concatenate(
                [np.ones(len(row[3])) if row[4] is None else row[4] for row in rows]
            )
        counts = np.array([len(row[3]) for row in rows])
        return _StackedLevel(
            np.vstack([row[1] for row in rows]),
            np.concatenate([row[2] for row in rows]),
            np.concatenate([row[3] for row in rows]),
            activation,
            np.array([row[0] for row in rows]),
            (np.concatenate(([0], np.cumsum(counts[:-1]))), counts),
        )

    def _eq28_force(
        self,
        stacked: _StackedLevel,
        scale: np.ndarray,
        scaled_jacobian: np.ndarray,
        projected: np.ndarray,
        whitened_jacobian: np.ndarray,
        bias_whitened: np.ndarray,
    ) -> np.ndarray:
        """Eq. (28): Γ = J_{k|<k}ᵀ (Λ_k F*_k + μ_k + p_k), with the level's own inertia Λ_k.

        In whitened coordinates Λ_k (F* + J A⁻¹ h − J̇ v) becomes S (Ĵ Ĵᵀ)⁺ S (…) with the
        unprojected scaled Jacobian Ĵ, and J_{k|<k}ᵀ = A W Z B̂ᵀ S⁻¹.
        """
        low, high = self._eigenvalue_band
        eigenvalues, eigenvectors = symmetric_eigen(scaled_jacobian @ scaled_jacobian.T)
        first_kept = int(np.searchsorted(eigenvalues, low, side="right"))
        if first_kept == len(eigenvalues):
            return np.zeros(projected.shape[1])
        eigenvalues, vectors = eigenvalues[first_kept:], eigenvectors[:, first_kept:]
        controlled = self._controlled_fraction(eigenvalues, high, vectors, stacked)
        own = scale * (stacked.command + whitened_jacobian @ bias_whitened - stacked.drift)
        gain = (1.0 if controlled is None else controlled) / np.maximum(
            eigenvalues, self._eigenvalue_floor
        )
        coefficients = (vectors.T @ own) * gain
        return projected.T @ (vectors @ coefficients)

    def _realize_with_supports(
        self, support_jacobian: np.ndarray, generalized: np.ndarray
    ) -> tuple[np.ndarray, SupportForces]:
        """Split Γ into actuator torques and support wrenches: Γ = Sᵀτ + J_sᵀ f.

        The base rows, Γ_base = J_s,baseᵀ f, fix the net wrench on the robot; the internal wrenches
        left free (the supports squeezing or twisting against each other) are chosen by the least
        ``Σ ‖f_i‖² + ‖m_i‖² / ℓ²`` over the supports' forces f_i [N] and moments m_i [N m], with
        ℓ = `ControllerSettings.support_moment_arm`. This is the least norm of forces spread over
        a sole of half width ℓ: a moment about the line between the feet is carried by shifting
        load from one foot to the other (lever: the stance width) rather than by each foot's
        ankle alone (lever: ℓ), which would tip the feet onto their edges. Every choice gives the
        same accelerations while the supports hold.

        Args:
            support_jacobian: the supports' stacked Jacobian J_s (level 0's rows).
            generalized: Γ (n).
        """
        base = ~self._actuated
        # Least weighted norm f = D u with J_bᵀ D u = Γ_b (J_b: the supports' base columns, full
        # column rank when the supports hold the base): u = (J_bᵀ D)ᵀ (J_bᵀ D² J_b)⁻¹ Γ_b, where
        # D = diag(1, 1, 1, ℓ, ℓ, ℓ) per support turns the weighted norm into ‖u‖.
        scaled = support_jacobian[:, base].T * self._support_metric
        gram = eigenpy.LLT(scaled @ scaled.T)
        wrench = self._support_metric * (scaled.T @ gram.solve(generalized[base]))
        torque = generalized - support_jacobian.T @ wrench
        torque[base] = 0.0
        wrenches = wrench.reshape(len(self.supports), -1)
        normal = wrenches[:, 2]
        tangential = np.hypot(wrenches[:, 0], wrenches[:, 1])
        friction = self.settings.friction
        pushing = normal > 0.0
        ratio = np.full(len(normal), math.inf)
        ratio[pushing] = tangential[pushing] / (friction * normal[pushing])
        return torque, SupportForces(
            wrenches=wrenches, friction_ratio=ratio, unilateral_violation=normal < 0.0
        )


@dataclass
class Stack:
    """A compiled behavior stack: the robot, its state and the controller driving it."""

    robot: Robot
    controller: PrioritizedController
    state: RobotState = field(init=False)

    def __post_init__(self) -> None:
        self.state = RobotState(self.robot)

    def tick(self, q: np.ndarray, v: np.ndarray, time: float) -> ControlOutput:
        """Update the state at (q, v, time) and compute the torque."""
        self.state.update(q, v, time)
        return self.controller.compute(self.state)
