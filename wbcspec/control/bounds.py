"""Torque and joint bounds inside the hierarchy: a lexicographic solve that keeps the priorities.

The paper's controller is a set of equalities. Actuator torques have limits and joints have
ranges and speeds; clipping the torque after the hierarchy is computed breaks the hierarchy (the
clipped torque accelerates the levels above), and nothing but the simulator's constraint solver
would know of the joint ranges. Here both are inequalities on the whitened force ũ = Wᵀ Γ of
`wbcspec.control` (W Wᵀ = A⁻¹, v̇ = W (ũ − h̃)):

* torque: τ_min ≤ T A W ũ ≤ τ_max, with T the map from the generalized force to actuator
  torques (the identity on a fixed base; on a floating base Γ minus the supports' share);
* joints: a_min ≤ W (ũ − h̃) ≤ a_max per limited joint, from `JointBounds`: the accelerations
  that keep the joint inside its range (less a margin) and below its speed limit;
* contacts, on a floating base with contact bounds: the supports' least-norm wrench
  f = K (A W ũ)_base kept admissible, G_c f ≤ g_c (`wbcspec.control.supports`), so that the
  supports realize the very torque the torque rows bound (were that wrench inadmissible, the
  supports would choose another, whose torque the torque rows know nothing of).

**When they act.** The controller first computes the paper's torque. Only when it breaks a
bound is the bounded problem solved, so every tick on which no bound is reached gives the
paper's torques exactly.

**The bounded problem** (in the line of the hierarchical QP of Escande, Mansard and Wieber
2014, written in the controller's whitened coordinates, where the paper's A⁻¹ metric is
Euclidean):

1. The bounds themselves are made consistent: the torque bounds are hard, and the joint and
   contact bounds soft (a slack weighted ``slack_weight``), in the QP
   ``min ½‖ũ − ũ*‖² + ½ w‖s‖²`` with ũ* the paper's force. What cannot be avoided (a joint that
   cannot be stopped within its margin with the torque it has, a wrench no admissible one can
   replace) widens that bound; the result ũ₀ is feasible for every bound that follows.
2. The levels, most important first. With ũ = ũ₀ + Z y (Z an orthonormal basis of what the
   levels above leave free; the identity before the first), level k solves
   ``min ½‖C_k (B_k ũ − t_k)‖² + ½ yᵀ R_k y + ½ ε ‖y‖²`` subject to every bound, where
   B_k are its normalized whitened rows (the paper's B̂), t_k its target (the task acceleration
   F*_k written for ũ: t_k = Ŝ (F*_k + J̃_k h̃ − J̇_k v); for eq. (28) the acceleration the
   paper's own torque gives the level), C_k the rows' activations (a barrier's ramp, a
   schedule's blend) and R_k the paper's singular floor, raised while a bound acts (a direction
   whose normalized singular value σ lies below ``weak_singular_value`` is commanded as if σ
   were that value). The tiny ε makes the step the least one among equally good ones: what the
   level does not decide stays as the start ũ₀ had it (the paper's force, as near as the bounds
   allow). Then the directions the level controls (σ at the paper's rank midpoint or above)
   leave Z: no level below can change this level's acceleration, whatever the bounds do to it.
   A level whose target the bounds make unreachable is brought as close as they allow, and the
   levels below give way first since they only get what is left.

Each level's problem keeps y = 0 feasible (its bounds are widened to contain the point it
starts from, against the solver's tolerance), so the sequence never becomes infeasible.
Solved with `daqp` (Arnström, Bemporad, Axehill 2022: a dual active-set solver made for small
dense QPs).
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import eigenpy
import numpy as np

from wbcspec import core as cores
from wbcspec.core import DEFAULT_CORE, CoreName, kernels
from wbcspec.robot import Robot
from wbcspec.state import RobotState

# daqp's infinity.
_INFINITY = 1e30
# A primal tolerance far below daqp's default (1e-6): a level above a bound that binds keeps its
# acceleration to about this, relative (N m and rad/s² are the constraints' units).
_SOLVER = {"primal_tol": 1e-10}


@dataclass(frozen=True)
class BoundSettings:
    """How the joint ranges and speeds become acceleration bounds, and the solve's weights.

    Attributes:
        enforce: solve the bounded problem where the paper's torque breaks a bound (False: the
            paper's torque, clipped to the actuators' limits, as a reference for tests of the
            paper's own equations; behavior files cannot turn the bounds off).
        joint_margin: distance inside each joint's range the bound holds [rad or m], so that
            the simulator's own limit constraint never has to act.
        max_joint_speed: speed limit of every joint [rad/s or m/s]; a model's own lower
            velocity limit (a URDF's) is kept.
        braking_fraction: share of a joint's torque left after its bias torque that the bound
            may demand to brake it (the rest stays for the behaviors and for coupling).
        max_braking: largest braking deceleration assumed for any joint [rad/s²], for joints
            whose torque would allow more (or that have no torque limit).
        weak_singular_value: while a bound acts, a direction whose normalized singular value
            lies below this is commanded as if it had this singular value (the paper's floor,
            raised): a level that can barely move along a direction (an arm stretched towards
            a target out of reach) then does not spend the torque the levels below need on it.
        slack_weight: weight of the joint bounds' slack against the distance to the paper's
            force when the bounds cannot all hold (step 1).
        regularization: ε, the weight of a level's step against its task (step 2), so that among
            equally good steps the least is taken; small against the normalized rows' unit
            scale.
    """

    enforce: bool = True
    joint_margin: float = 0.005
    max_joint_speed: float = 8.0
    braking_fraction: float = 0.2
    max_braking: float = 500.0
    weak_singular_value: float = 0.2
    slack_weight: float = 1e4
    regularization: float = 1e-12


class JointBounds:
    """Joint-acceleration bounds that keep every limited joint inside its range and speed.

    For a joint at position q with velocity q̇ and the control period T, the upper bound is

        d = q_max − margin − q − q̇ T            (distance left after this tick at this speed)
        v_allowed = sign(d) min(√(2 a_b |d|), v_max)
        q̈ ≤ max((v_allowed − q̇) / T, −2 a_b)

    with a_b = braking_fraction (τ_max − |h_i|) / A_ii the deceleration the joint's own torque
    can deliver (h the bias, A_ii its inertia), capped at ``max_braking``: the joint may move
    towards its limit only as fast as it can still stop before it, never faster than v_max, and
    the bound never asks for more braking than the torque can give (2 a_b, against the
    coupling the per-joint estimate ignores). Past the margin, v_allowed turns negative and
    brings the joint back. The lower bound is the mirror image. Away from the limits the bounds
    are (v_max ∓ q̇) / T, thousands of rad/s² at 1 kHz: inactive.

    Args:
        robot: the robot (its joints' ranges and torque limits).
        control_period: T [s].
        settings: margins and speeds.
        core: the implementation of the bounds' arithmetic (`wbcspec.core`): the compiled
            ``joint_acceleration_bounds``, or numpy's (`joint_acceleration_bounds` here).
    """

    def __init__(
        self,
        robot: Robot,
        control_period: float,
        settings: BoundSettings,
        core: CoreName = DEFAULT_CORE,
    ) -> None:
        self.settings = settings
        self._bounds = (
            joint_acceleration_bounds
            if core == "numpy"
            else kernels(core).joint_acceleration_bounds
        )
        self.period = control_period
        joints = [joint for joint in robot.joints if robot.actuated[joint.v_index]]
        self.names = [joint.name for joint in joints]
        self.v_indices = np.array([joint.v_index for joint in joints], dtype=int)
        self.q_indices = np.array([joint.q_index for joint in joints], dtype=int)
        margin = settings.joint_margin
        lower = np.array([joint.lower for joint in joints], dtype=float)
        upper = np.array([joint.upper for joint in joints], dtype=float)
        # A range narrower than two margins keeps its middle.
        middle = 0.5 * (lower + upper)
        self.lower = np.minimum(lower + margin, middle)
        self.upper = np.maximum(upper - margin, middle)
        # The model's own velocity limit where it gives one (a URDF's), else the setting's.
        model_limits = np.asarray(robot.model.velocityLimit, dtype=float)[self.v_indices]
        given = np.isfinite(model_limits) & (model_limits > 0.0) & (model_limits < 1e6)
        self.max_speed = np.where(
            given,
            np.minimum(model_limits, settings.max_joint_speed),
            settings.max_joint_speed,
        )
        self.torque_limits = robot.torque_limits[self.v_indices]

    def __len__(self) -> int:
        return len(self.v_indices)

    def _constants(self) -> tuple:
        """The bounds' arguments that do not change from tick to tick, in the order of
        `joint_acceleration_bounds` after the state's."""
        settings = self.settings
        return (
            self.q_indices,
            self.v_indices,
            self.lower,
            self.upper,
            self.max_speed,
            self.torque_limits,
            self.period,
            settings.braking_fraction,
            settings.max_braking,
        )

    def compiled_check(self, torque_limits: np.ndarray):
        """The compiled core's check of a torque against these bounds and the torque limits
        (`wbcspec._core.BoundsCheck`: ``breaks(q, v, A, h, τ, W, Wᵀ Γ, h̃)`` is
        `acceleration_bounds` at the state, then the reference's ``breaks_bounds``), holding the
        joints' arrays; None without the compiled core."""
        if cores.compiled is None:
            return None
        return cores.compiled.BoundsCheck(*self._constants(), torque_limits)

    def acceleration_bounds(self, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint accelerations [rad/s²] allowed at this tick, per bounded joint
        (in the order of `v_indices`)."""
        return self._bounds(state.q, state.v, state.mass_matrix, state.bias, *self._constants())


def joint_acceleration_bounds(
    q: np.ndarray,
    v: np.ndarray,
    mass_matrix: np.ndarray,
    bias: np.ndarray,
    q_indices: np.ndarray,
    v_indices: np.ndarray,
    lower_position: np.ndarray,
    upper_position: np.ndarray,
    max_speed: np.ndarray,
    torque_limits: np.ndarray,
    period: float,
    braking_fraction: float,
    max_braking: float,
) -> tuple[np.ndarray, np.ndarray]:
    """`JointBounds.acceleration_bounds` on plain arrays (the numpy reference of the compiled
    core's): (lower, upper) q̈ [rad/s²] per bounded joint, from the full q, v, A and h, the
    joints' indices, their ranges with the margins applied [rad], speed limits [rad/s] and
    torque limits [N m]."""
    q = q[q_indices]
    v = v[v_indices]
    inertia = mass_matrix[v_indices, v_indices]
    spare = np.maximum(torque_limits - np.abs(bias[v_indices]), 0.0)
    braking = np.minimum(braking_fraction * spare / inertia, max_braking)
    # A joint without torque to spare still gets a small braking allowance: its bound must
    # not demand an infinite deceleration.
    braking = np.maximum(braking, 1.0)
    ahead = v * period
    upper_left = upper_position - q - ahead
    lower_left = q - lower_position + ahead
    upper_speed = np.sign(upper_left) * np.minimum(
        np.sqrt(2.0 * braking * np.abs(upper_left)), max_speed
    )
    lower_speed = np.sign(lower_left) * np.minimum(
        np.sqrt(2.0 * braking * np.abs(lower_left)), max_speed
    )
    upper = np.maximum((upper_speed - v) / period, -2.0 * braking)
    lower = np.minimum((-lower_speed - v) / period, 2.0 * braking)
    # Both sides cannot hold (a joint pushed past both margins at once): its middle.
    crossed = lower > upper
    if crossed.any():
        middle = 0.5 * (lower + upper)
        lower = np.where(crossed, middle, lower)
        upper = np.where(crossed, middle, upper)
    return lower, upper


@dataclass
class BoundedLevel:
    """One level's rows for the bounded solve.

    Attributes:
        rows: B, normalized whitened rows (m x n), the paper's B̂ before projection.
        target: t, what B ũ should equal (m).
        weights: per row its activation in (0, 1] (a barrier's ramp, a schedule's blend).
    """

    rows: np.ndarray
    target: np.ndarray
    weights: np.ndarray


@dataclass
class BoundedResult:
    """The bounded solve's whitened force and how it came about.

    Attributes:
        force: ũ, the whitened force that meets every bound.
        level_forces: per level the part of ũ along the directions it controls, Q_k Q_kᵀ ũ
            (n x levels): the levels' directions are orthonormal and each is orthogonal to those
            above, so no level's part accelerates a level above it.
        free_force: the part of ũ along no level's directions (gravity and damping of the
            rest).
        widened: the joint bounds had to be widened (a joint could not be held in its margin).
        failures: levels whose QP the solver did not solve (they kept y = 0).
    """

    force: np.ndarray
    level_forces: np.ndarray
    free_force: np.ndarray
    widened: bool
    failures: int


class BoundedHierarchy:
    """The lexicographic bounded solve of the module's notes.

    Args:
        settings: weights of the solve.
        rank_midpoint: normalized singular value at which the paper's controller counts a
            direction as controlled (its directions at or above it leave the free space).
        singular_floor: the paper's floor on a direction's normalized singular value.
        rank_threshold: the paper's normalized singular value below which a direction is no
            direction of the level.
    """

    def __init__(
        self,
        settings: BoundSettings,
        rank_midpoint: float,
        singular_floor: float,
        rank_threshold: float,
    ):
        self.settings = settings
        self.midpoint_square = rank_midpoint**2
        self.dropped_square = rank_threshold**2
        self.floor_squared = max(singular_floor, settings.weak_singular_value) ** 2

    def solve(
        self,
        paper_force: np.ndarray,
        levels: list[BoundedLevel | None],
        constraints: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        soft: slice,
    ) -> BoundedResult:
        """The bounded whitened force.

        Args:
            paper_force: ũ*, the paper's whitened force at this tick.
            levels: per level its rows, None for a level with no acting row.
            constraints: G, the bounds' rows over ũ (torque rows, then the soft ones).
            lower, upper: l ≤ G ũ ≤ u.
            soft: the rows of G that step 1 may widen (the joint and contact bounds).
        """
        settings = self.settings
        n = len(paper_force)
        start, lower, upper, widened = self._consistent_start(
            paper_force, constraints, lower, upper, soft
        )
        force = start.copy()
        basis: np.ndarray | None = None  # Z; None is the identity
        directions: list[np.ndarray | None] = []
        failures = 0
        epsilon = settings.regularization
        for level in levels:
            free = n if basis is None else basis.shape[1]
            if level is None or free == 0:
                directions.append(None)
                continue
            root = np.sqrt(level.weights)
            projected = level.rows if basis is None else level.rows @ basis
            weighted = root[:, None] * projected
            residual = root * (level.rows @ force - level.target)
            # The level's directions in the free space: eigenvectors of MᵀM, σ² its eigenvalues
            # (ascending), without an SVD's cost.
            gram = weighted.T @ weighted
            solver = eigenpy.SelfAdjointEigenSolver(gram)
            squares, vectors = solver.eigenvalues(), solver.eigenvectors()
            # The paper's floor: a direction of σ below it is commanded as if σ were the floor,
            # i.e. regularized towards no step by floor² − σ². Directions below the paper's rank
            # band are no directions of the level (the levels below may need them freely).
            shortfall = np.where(
                squares >= self.dropped_square, np.maximum(self.floor_squared - squares, 0.0), 0.0
            )
            hessian = gram + (vectors * shortfall) @ vectors.T
            hessian[np.diag_indices_from(hessian)] += epsilon
            linear = weighted.T @ residual
            reduced = constraints if basis is None else constraints @ basis
            at = constraints @ force
            # y = 0 stays feasible whatever the solver's tolerance did above.
            step_upper = np.maximum(upper - at, 0.0)
            step_lower = np.minimum(lower - at, 0.0)
            solution, _, flag, _ = daqp.solve(
                hessian, linear, reduced, step_upper, step_lower, **_SOLVER
            )
            if flag < 1 or not np.all(np.isfinite(solution)):
                failures += 1
                solution = np.zeros(free)
            force = force + (solution if basis is None else basis @ solution)
            # The directions the level controls leave the free space.
            kept = int(np.searchsorted(squares, self.midpoint_square))
            if kept == len(squares):
                directions.append(None)
                continue
            taken, remaining = vectors[:, kept:], vectors[:, :kept]
            directions.append(taken if basis is None else basis @ taken)
            basis = remaining if basis is None else basis @ remaining
        level_forces = np.zeros((n, len(levels)))
        last = None
        for index, taken in enumerate(directions):
            if taken is not None:
                level_forces[:, index] = taken @ (taken.T @ force)
                last = index
        free = force - level_forces.sum(axis=1)
        if last is not None and np.linalg.norm(free) <= 1e-12 * np.linalg.norm(force):
            # The levels took every direction that carries force: what is left is rounding.
            level_forces[:, last] += free
            free = np.zeros(n)
        return BoundedResult(force, level_forces, free, widened, failures)

    def _consistent_start(
        self,
        paper_force: np.ndarray,
        constraints: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        soft: slice,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """Step 1: the force nearest the paper's with hard torque and soft joint and contact bounds.

        Variables [s; ũ] (daqp's simple bounds come first: s ≥ 0), one slack per soft row,
        which widens both of its sides. Returns ũ₀ and the bounds widened to hold at ũ₀.
        """
        n = len(paper_force)
        soft_rows = np.arange(len(lower))[soft]
        count = len(soft_rows)
        weight = self.settings.slack_weight
        hessian = np.zeros((count + n, count + n))
        hessian[np.arange(count), np.arange(count)] = weight
        hessian[np.arange(count, count + n), np.arange(count, count + n)] = 1.0
        linear = np.concatenate([np.zeros(count), -paper_force])
        hard = np.setdiff1d(np.arange(len(lower)), soft_rows)
        selected = np.zeros((count, count))
        selected[np.arange(count), np.arange(count)] = 1.0
        rows = np.vstack(
            [
                np.hstack([np.zeros((len(hard), count)), constraints[hard]]),
                # G ũ + s ≥ l and G ũ − s ≤ u.
                np.hstack([selected, constraints[soft_rows]]),
                np.hstack([-selected, constraints[soft_rows]]),
            ]
        )
        row_upper = np.concatenate([upper[hard], np.full(count, _INFINITY), upper[soft_rows]])
        row_lower = np.concatenate([lower[hard], lower[soft_rows], np.full(count, -_INFINITY)])
        bound_upper = np.concatenate([np.full(count, _INFINITY), row_upper])
        bound_lower = np.concatenate([np.zeros(count), row_lower])
        solution, _, flag, _ = daqp.solve(
            hessian, linear, rows, bound_upper, bound_lower, **_SOLVER
        )
        solved = flag >= 1 and bool(np.all(np.isfinite(solution)))
        # Unsolved: the torque bounds alone, which Γ = 0 meets; start from there.
        start = solution[count:] if solved else np.zeros(n)
        at = constraints @ start
        # Widened beyond the solver's tolerance.
        tolerance = 1e-6 * (1.0 + np.abs(lower[soft_rows]) + np.abs(upper[soft_rows]))
        widened = bool(
            np.any(at[soft_rows] < lower[soft_rows] - tolerance)
            or np.any(at[soft_rows] > upper[soft_rows] + tolerance)
        )
        return start, np.minimum(lower, at), np.maximum(upper, at), widened
