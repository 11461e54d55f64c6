"""Contact wrenches a floating base can get from its supports: admissible, and realized by priority.

The stack's generalized force Γ is realized by actuator torques and support wrenches,
Γ = Sᵀ τ + J_sᵀ f. The base rows, J_s,baseᵀ f = Γ_base, fix the net wrench on the robot; with two
flat feet 12 wrench components meet 6 equations, so 6 internal wrenches are free to choose.

**Admissible wrench.** Per support, in its sole's axes (R the support frame's rotation,
f_l = Rᵀ f, m_l = Rᵀ m about the frame's origin; the sole's plane lies a depth d below the frame
along its z axis, d = 0 for a frame on its sole and the ankle's height for a URDF's ankle frame,
so the moment about the point of the sole under the frame is m_s = m_l + d e_z × f_l =
(m_x − d f_y, m_y + d f_x, m_z)):

* unilateral: f_z ≥ f_min (a small minimum normal force, so a foot never unloads to nothing);
* friction, a pyramid inside the cone: |f_x|, |f_y| ≤ μ' f_z with μ' = κ_f μ / √2 (κ_f =
  `FRICTION_MARGIN`: a lightly loaded sole creeps on MuJoCo's soft contacts well inside the cone);
* centre of pressure p = (−m_s,y / f_z, m_s,x / f_z) inside the sole's rectangle shrunk by κ
  (`BOUND_MARGIN`):
  c_x − κ X ≤ p_x ≤ c_x + κ X and the same in y (X, Y its half sizes, c its centre);
* yaw moment: |m_z| ≤ μ' κ min(X, Y) f_z, a conservative bound on what friction allows.

A point contact has the first two only (a force, no moment), in world axes (the floor's normal z,
whatever the tilt of its frame). Every row is linear in f: G f ≤ g.

**Split.** The least-norm split (the least Σ ‖f_i‖² + ‖m_i‖² / ℓ², a load spread over a sole of
half width ℓ, `ControllerSettings.support_moment_arm`) is kept whenever it is admissible; the
torques are then exactly those of the unbounded controller. Otherwise the wrench is the nearest
admissible one in the same metric that still realizes the base rows: with f = D u, D = diag(1, 1,
1, ℓ, ℓ, ℓ) per support,

    minimize ‖u − u₀‖²   subject to   J_bᵀ D u = Γ_b,   G D u ≤ g,

a small QP solved by `daqp` (a dual active-set solver for small dense problems), warm-started
from the previous tick's active set.

**Giving way.** When no admissible wrench realizes Γ_b, the levels give way from the lowest up,
the supports last. First what no level controls (the free space's damping and gravity
compensation) is dropped; then the lowest level may change its accelerations, then it and the one
above, and so on: level k changes by a whitened force Q_kᵀ y_k along its own directions taken
orthogonal to those of the supports and of every level above it (`SupportSplit._give_way`), so
the supports stay at rest and every level above k keeps its accelerations exactly, while the
QP chooses y_k (weighted, the lowest level cheapest) together with the wrench. Each level keeps
its share of gravity compensation: only what it adds to its accelerations changes. A posture
that gives way this way turns the upper body to carry the moment the soles cannot (the hip
strategy); a centre of mass that gives way accelerates no more than the soles' centres of
pressure allow. Only when even the supports' own force has no admissible wrench are the base
rows given up, in least squares with the bounds kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, cast

import daqp
import eigenpy
import mujoco
import numpy as np

from wbcspec.tasks import PoseTask

SupportKind = Literal["flat", "point"]

# Margin κ on the friction pyramid and the sole's footprint: the planned wrench stays this far
# inside what the floor and the sole allow, so model errors do not tip it over the edge.
BOUND_MARGIN = 0.9
# Margin on the friction pyramid: a sole loaded lightly slides on MuJoCo's soft contacts well
# before the cone's edge, so the planned tangential force keeps further inside it.
FRICTION_MARGIN = 0.6
# Weight of the tangential forces and yaw moments in the wrench's cost.
TANGENTIAL_WEIGHT = 0.0
# Smallest normal force a support is asked for [N].
MIN_NORMAL_FORCE = 10.0
# The cost of a level's giving way grows by this factor per level up (the lowest gives way
# first), over at most this many levels, so that the QP keeps its conditioning.
_GIVE_WAY_STEP = 100.0
_GIVE_WAY_LEVELS = 4
# A bound counts as active when the planned wrench is within this of it [N, N m].
_ACTIVE_TOLERANCE = 1e-6


_WORLD_AXES = np.eye(3)
_WORLD_AXES.setflags(write=False)


@dataclass(frozen=True)
class Sole:
    """A support's contact with the floor, in its frame's axes.

    Attributes:
        kind: "flat" (a sole: force and moment) or "point" (a force only).
        friction: Coulomb friction coefficient μ between the sole and the floor.
        half_size: (X, Y) half sizes of the sole's rectangle [m] (flat only).
        centre: (c_x, c_y) of the rectangle in the frame's x-y plane [m] (flat only).
        depth: d, how far the sole's plane lies below the frame along the frame's z axis [m]
            (flat only; 0 for a frame on its sole).
    """

    kind: SupportKind = "flat"
    friction: float = 1.0
    half_size: tuple[float, float] = (0.05, 0.05)
    centre: tuple[float, float] = (0.0, 0.0)
    depth: float = 0.0

    @property
    def dim(self) -> int:
        return 6 if self.kind == "flat" else 3

    def local_bounds(self, min_normal_force: float) -> tuple[np.ndarray, np.ndarray]:
        """(G_l, g): the bounds G_l [f_l; m_l] ≤ g in the sole's axes (see the module's notes)."""
        mu = FRICTION_MARGIN * self.friction / math.sqrt(2.0)
        rows = [
            [0.0, 0.0, -1.0],
            [1.0, 0.0, -mu],
            [-1.0, 0.0, -mu],
            [0.0, 1.0, -mu],
            [0.0, -1.0, -mu],
        ]
        if self.kind == "point":
            matrix = np.array(rows)
        else:
            x, y = (BOUND_MARGIN * size for size in self.half_size)
            cx, cy = self.centre
            yaw = mu * min(x, y)
            matrix = np.zeros((11, 6))
            matrix[:5, :3] = rows
            # p_x = −m_s,y / f_z ≤ c_x + X  ⇔  −m_y − d f_x − (c_x + X) f_z ≤ 0, and so on,
            # with the sole's moment m_s = (m_x − d f_y, m_y + d f_x, m_z) (the module's notes).
            d = self.depth
            matrix[5, [4, 0, 2]] = [-1.0, -d, -(cx + x)]
            matrix[6, [4, 0, 2]] = [1.0, d, cx - x]
            matrix[7, [3, 1, 2]] = [1.0, -d, -(cy + y)]
            matrix[8, [3, 1, 2]] = [-1.0, d, cy - y]
            matrix[9, [5, 2]] = [1.0, -yaw]
            matrix[10, [5, 2]] = [-1.0, -yaw]
        limits = np.zeros(len(matrix))
        limits[0] = -min_normal_force
        return matrix, limits


@dataclass
class SupportForces:
    """Contact wrenches the controller expects at the supports, and their feasibility.

    Attributes:
        wrenches: per support [force; torque] in world axes at the support frame [N, N m]
            (a point contact's torque is zero).
        friction_ratio: per support ‖f_t‖ / (μ f_n) in the sole's axes (> 1 leaves the cone);
            NaN for a support that does not push on the floor (its violation flag says so).
        unilateral_violation: per support, the normal force pulls on the floor.
        names: the supports' names, in the order of the rows above.
        centre_of_pressure: per support the centre of pressure in world coordinates [m] (a
            point contact's own point; NaN where the support does not push).
        bound_active: per support, one of its bounds (friction, minimum normal force, centre of
            pressure, yaw moment) shaped the wrench.
        given_way: per level (in the controller's order, the supports first), whether it gave
            way (its accelerations changed so that an admissible wrench exists); None on a tick
            with no bound active.
    """

    wrenches: np.ndarray
    friction_ratio: np.ndarray
    unilateral_violation: np.ndarray
    names: tuple[str, ...]
    centre_of_pressure: np.ndarray | None = None
    bound_active: np.ndarray | None = None
    given_way: np.ndarray | None = field(default=None)


def support_frame_id(task) -> int:
    """The Pinocchio frame of a support task (a pose task for a sole, a point task for a point)."""
    translation = getattr(task, "translation", None)
    return translation.frame_id if translation is not None else task.frame_id


def support_soles(
    robot, supports: list, given: tuple = (), friction: float = 1.0, moment_arm: float = 0.05
) -> list[Sole]:
    """The supports' contacts: those `given` (one per support), else each support's own (a
    compiled file's support carries the contact it was validated as), else found from the
    model's geometry, else a square sole of half size `moment_arm` with `friction`.

    A support is flat when its task is a `PoseTask` (position and orientation), a point
    otherwise.
    """
    if given:
        if len(given) != len(supports):
            raise ValueError(f"{len(given)} soles for {len(supports)} supports in the settings")
        return list(given)
    soles = []
    for task in supports:
        if (sole := getattr(task, "sole", None)) is not None:
            soles.append(sole)
            continue
        kind = "flat" if isinstance(task, PoseTask) else "point"
        name = robot.model.frames[support_frame_id(task)].name
        try:
            soles.append(find_sole(robot.mj_model, name, kind))
        except SoleError:
            soles.append(Sole(kind, friction, (moment_arm, moment_arm)))
    return soles


class _Solver:
    """One `daqp` workspace for QPs of a fixed shape: set up once, then updated and warm-started."""

    def __init__(self) -> None:
        self._model = None
        self._shape: tuple | None = None

    def solve(self, hessian, linear, constraints, upper, lower, sense):
        shape = (hessian.shape, constraints.shape, len(upper))
        if self._model is None or shape != self._shape:
            self._model = daqp.Model()
            flag, _ = self._model.setup(hessian, linear, constraints, upper, lower, sense)
            self._shape = shape
            if flag < 0:
                self._model = None
                return None
        else:
            self._model.update(H=hessian, f=linear, A=constraints, bupper=upper, blower=lower)
        x, _, exitflag, _ = self._model.solve()
        if exitflag < 1:
            # Infeasible (or failed): the next problem starts from scratch.
            self._model = None
            return None
        return np.asarray(x)


class SupportSplit:
    """Splits Γ into actuator torques and admissible support wrenches (see the module's notes).

    Args:
        soles: per support its contact.
        frame_ids: per support its Pinocchio frame.
        names: per support its name.
        base: the floating base's coordinates (a slice or indices).
        moment_arm: ℓ [m] of the least-norm metric.
        friction: μ of the friction ratio reported for a support whose sole says nothing else.
        min_normal_force: f_min [N].
        bounded: False keeps the least-norm split always (the wrenches only reported).
    """

    def __init__(
        self,
        soles: list[Sole],
        frame_ids: list[int],
        names: tuple[str, ...],
        base,
        moment_arm: float,
        min_normal_force: float = MIN_NORMAL_FORCE,
        bounded: bool = True,
    ) -> None:
        self.soles = soles
        self.frame_ids = frame_ids
        self.names = names
        self.base = base
        self.bounded = bounded
        self.dims = [sole.dim for sole in soles]
        self.offsets = np.cumsum([0, *self.dims])
        self.metric = np.concatenate(
            [
                np.array([1.0, 1.0, 1.0, moment_arm, moment_arm, moment_arm])[:dim]
                for dim in self.dims
            ]
            or [np.zeros(0)]
        )
        self._local = [sole.local_bounds(min_normal_force) for sole in soles]
        self._bound_rows = np.cumsum([0, *(len(bounds[0]) for bounds in self._local)])
        self._limits = np.concatenate([bounds[1] for bounds in self._local] or [np.zeros(0)])
        self._friction = np.array([sole.friction for sole in soles])
        # Cost ‖u − u₀‖² + w ‖u_t‖² with u_t the tangential forces and yaw moments: the nearest
        # admissible wrench also leans on friction as little as it can (no internal shear).
        tangential = np.concatenate(
            [np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1.0])[:dim] for dim in self.dims] or [np.zeros(0)]
        )
        self._cost = np.diag(1.0 + TANGENTIAL_WEIGHT * tangential)
        self._wrench_solver = _Solver()
        self._give_way_solver = _Solver()
        self._least_squares_solver = _Solver()

    @classmethod
    def for_supports(
        cls, robot, supports: list, settings, base, names: tuple[str, ...], bounded: bool = True
    ) -> SupportSplit:
        """The split of a controller's supports, from its `ControllerSettings` (their soles,
        friction, moment arm and minimum normal force)."""
        return cls(
            support_soles(
                robot,
                supports,
                settings.soles,
                settings.friction,
                settings.support_moment_arm,
            ),
            [support_frame_id(task) for task in supports],
            names,
            base,
            settings.support_moment_arm,
            settings.min_normal_force,
            bounded,
        )

    def footprint(self, state) -> np.ndarray:
        """World corners of every support's footprint at the state (`sole_corners`) [m]."""
        corners = []
        for sole, frame in zip(self.soles, self.frame_ids, strict=True):
            placement = state.frame_placement(frame)
            corners.append(sole_corners(sole, placement.rotation, placement.translation))
        return np.vstack(corners)

    def capture_point(self, state) -> tuple[np.ndarray, float]:
        """(ξ, its margin [m]): the instantaneous capture point ξ = x + ẋ / ω₀ on the ground
        (ω₀ = √(g / z), z the CoM's height above the supports), and its signed distance to the
        nearest edge of the supports' polygon (> 0 inside; `polygon_margin`)."""
        footprint = self.footprint(state)
        ground = float(footprint[:, 2].mean())
        omega = math.sqrt(GRAVITY / max(float(state.com[2]) - ground, 1e-3))
        point = state.com[:2] + state.com_velocity[:2] / omega
        capture = np.array([point[0], point[1], ground])
        return capture, polygon_margin(support_polygon(footprint), capture)

    def split(
        self,
        state,
        support_jacobian: np.ndarray,
        generalized: np.ndarray,
        level_torques: np.ndarray | None = None,
        level_jacobians: Callable[[], list[np.ndarray | None]] | None = None,
    ) -> tuple[np.ndarray, SupportForces, bool]:
        """(τ, the wrenches, whether a bound shaped them) for Γ = `generalized`.

        Args:
            state: the updated robot state (the support frames' placements, A and W).
            support_jacobian: the supports' stacked Jacobian J_s (level 0's rows).
            generalized: Γ (n).
            level_torques: per level its generalized force (n x levels, the supports first);
                Γ minus their sum is what no level controls. The force of a level that gives
                way is added to its column in place, so that the columns show what was realized
                and still add up, with the rest, to the torque.
            level_jacobians: gives per level its stacked Jacobian (None for a level with no
                rows), the supports first; asked only on a tick where levels must give way.
                None (or no `level_torques`): no level gives way.
        """
        base = self.base
        # Least weighted norm f = D u with J_bᵀ D u = Γ_b (J_b: the supports' base columns, full
        # column rank when the supports hold the base): u = (J_bᵀ D)ᵀ (J_bᵀ D² J_b)⁻¹ Γ_b, where
        # D = diag(1, 1, 1, ℓ, ℓ, ℓ) per support turns the weighted norm into ‖u‖.
        scaled = support_jacobian[:, base].T * self.metric
        gram = eigenpy.LLT(scaled @ scaled.T)
        wrench = self.metric * (scaled.T @ gram.solve(generalized[base]))
        rotations = self._contact_axes(state)
        active = False
        given_way = None
        bounds = limits = None
        if self.bounded:
            bounds = self._world_bounds(rotations)
            limits = self._limits
            if np.any(bounds @ wrench > limits):
                active = True
                generalized, wrench, given_way = self._admissible(
                    state,
                    scaled,
                    bounds,
                    limits,
                    wrench,
                    generalized,
                    level_torques,
                    level_jacobians,
                )
        torque = generalized - support_jacobian.T @ wrench
        torque[base] = 0.0
        forces = self._report(state, rotations, wrench, bounds, limits, active)
        forces.given_way = given_way
        return torque, forces, active

    def admissible(self, state) -> tuple[np.ndarray, np.ndarray]:
        """(G, g): the admissible wrenches at the state, G f ≤ g on the stacked world wrenches
        (for a controller that keeps them inside its own problem)."""
        rotations = self._contact_axes(state)
        return self._world_bounds(rotations), self._limits

    def report(self, state, wrench: np.ndarray) -> SupportForces:
        """The `SupportForces` of stacked world wrenches chosen elsewhere, with each support's
        bounds checked for activity."""
        rotations = self._contact_axes(state)
        return self._report(
            state, rotations, wrench, self._world_bounds(rotations), self._limits, True
        )

    def _contact_axes(self, state) -> list[np.ndarray]:
        """Per support the axes its bounds are taken in: a sole's frame (its normal the frame's
        z), the world's for a point contact (the floor's normal, whatever the frame's tilt)."""
        return [
            _WORLD_AXES if sole.kind == "point" else state.frame_placement(frame).rotation
            for sole, frame in zip(self.soles, self.frame_ids, strict=True)
        ]

    def _world_bounds(self, rotations: list[np.ndarray]) -> np.ndarray:
        """G: the bounds on the stacked world wrenches, G_l blockdiag(Rᵀ, Rᵀ) per support."""
        total = self._bound_rows[-1]
        bounds = np.zeros((total, self.offsets[-1]))
        for index, ((local, _), rotation) in enumerate(zip(self._local, rotations, strict=True)):
            rows = slice(self._bound_rows[index], self._bound_rows[index + 1])
            start = self.offsets[index]
            bounds[rows, start : start + 3] = local[:, :3] @ rotation.T
            if self.dims[index] == 6:
                bounds[rows, start + 3 : start + 6] = local[:, 3:] @ rotation.T
        return bounds

    @staticmethod
    def _level_directions(state, jacobians: list[np.ndarray | None]) -> list[np.ndarray | None]:
        """Per level below the supports, Q_k: orthonormal whitened directions (rows) of its own
        rows, orthogonal to those of the supports and of every level above it.

        A whitened force ũ = Q_kᵀ y, the generalized force A W Q_kᵀ y, then accelerates neither
        the supports nor any level above k (J_i A⁻¹ A W Q_kᵀ = J̃_i Q_kᵀ = 0), only level k and
        the levels below it.
        """
        whitening = state.whitening
        taken = None
        directions: list[np.ndarray | None] = [None]
        for index, jacobian in enumerate(jacobians):
            if jacobian is None or not len(jacobian):
                if index:
                    directions.append(None)
                continue
            rows = jacobian @ whitening
            # The rows' size before projection sets the rank tolerance (the Frobenius norm: a
            # second SVD for the spectral norm would double the cost for a tolerance).
            scale = max(float(np.linalg.norm(rows)), 1e-300)
            if taken is not None:
                rows = rows - (rows @ taken.T) @ taken
            _, singular, vectors = np.linalg.svd(rows, full_matrices=False)
            own = vectors[singular > 1e-6 * scale]
            if index:
                directions.append(own if len(own) else None)
            taken = own if taken is None else np.vstack((taken, own))
        return directions

    def _admissible(
        self,
        state,
        scaled: np.ndarray,
        bounds: np.ndarray,
        limits: np.ndarray,
        least_norm: np.ndarray,
        generalized: np.ndarray,
        level_torques: np.ndarray | None,
        level_jacobians,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(Γ as realized, the admissible wrench, per level whether it gave way) when the
        least-norm split is not admissible."""
        metric = self.metric
        size = len(metric)
        base = self.base
        inequalities = bounds * metric
        target = least_norm / metric
        equalities = scaled  # J_bᵀ D
        rows = len(equalities)
        constraints = np.vstack((equalities, inequalities))
        sense = np.zeros(len(constraints), dtype=np.int32)
        sense[:rows] = 5
        free_below = np.full(len(limits), -1e30)

        def nearest_admissible(wanted: np.ndarray):
            """The admissible wrench nearest the least-norm one that realizes base rows `wanted`."""
            return self._wrench_solver.solve(
                self._cost,
                -target,
                constraints,
                np.concatenate((wanted, limits)),
                np.concatenate((wanted, free_below)),
                sense,
            )

        wanted = generalized[base]
        solution = nearest_admissible(wanted)
        count = 0 if level_torques is None else level_torques.shape[1]
        given_way = np.zeros(count, dtype=bool) if count else None
        if solution is not None:
            return generalized, metric * solution, given_way
        if level_torques is not None and level_jacobians is not None:
            # First what no level controls gives way (its damping and gravity compensation in
            # the free space), wholly: it has no acceleration to keep.
            free = generalized - level_torques.sum(axis=1)
            if float(np.linalg.norm(free[base])) > 1e-9 * max(1.0, float(np.abs(wanted).max())):
                generalized = generalized - free
                wanted = generalized[base]
                solution = nearest_admissible(wanted)
                if solution is not None:
                    return generalized, metric * solution, given_way
            realized = self._give_way(
                state,
                constraints,
                sense,
                rows,
                limits,
                target,
                generalized,
                level_torques,
                level_jacobians(),
                given_way,
            )
            if realized is not None:
                return realized
        # Not even the supports' own force has an admissible wrench: the base rows are met in
        # least squares (in N and N m, as the Jacobian gives them) with every bound kept.
        wanted = generalized[base]
        hessian = equalities.T @ equalities + 1e-6 * np.eye(size)
        linear = -(equalities.T @ wanted) - 1e-6 * target
        solution = self._least_squares_solver.solve(
            hessian,
            linear,
            inequalities,
            limits,
            free_below,
            np.zeros(len(limits), dtype=np.int32),
        )
        if solution is None:
            return generalized, least_norm, given_way
        return generalized, metric * solution, given_way

    def _give_way(
        self,
        state,
        constraints: np.ndarray,
        sense: np.ndarray,
        rows: int,
        limits: np.ndarray,
        target: np.ndarray,
        generalized: np.ndarray,
        level_torques: np.ndarray,
        jacobians: list[np.ndarray | None],
        given_way: np.ndarray | None,
    ):
        """Levels give way from the lowest up: (Γ, f, given way) of the first set of lowest
        levels whose accelerations can change so that an admissible wrench exists; None when
        not even all of them can.

        Level k gives way by a whitened force Q_kᵀ y_k in its own directions (see
        `_level_directions`), which leaves the supports and the levels above it untouched. With
        the levels k and below free, x = [y_k; …; y_last; u] solves

            minimize ‖u − u₀‖² + Σ_j c_j ‖y_j‖²   subject to   J_bᵀ D u − Σ_j B_j y_j = Γ_b,
            G D u ≤ g,

        B_j = (A W Q_jᵀ)_base, c_j growing a hundredfold per level up (the lowest cheapest).
        """
        base = self.base
        directions = self._level_directions(state, jacobians)
        force_maps = [
            None if rows_k is None else state.mass_matrix @ (state.whitening @ rows_k.T)
            for rows_k in directions
        ]
        levels = [index for index in range(1, len(directions)) if directions[index] is not None]
        size = len(target)
        wanted = generalized[base]
        for first in range(len(levels) - 1, -1, -1):
            free = levels[first:]
            # `levels`: the levels that have directions (and so force maps).
            widths = [len(cast(np.ndarray, directions[index])) for index in free]
            extra = sum(widths)
            weights = np.concatenate(
                [
                    np.full(width, _GIVE_WAY_STEP ** min(position, _GIVE_WAY_LEVELS))
                    for position, width in zip(range(len(free) - 1, -1, -1), widths, strict=True)
                ]
            )
            hessian = np.zeros((extra + size, extra + size))
            hessian[np.arange(extra), np.arange(extra)] = weights
            hessian[extra:, extra:] = self._cost
            linear = np.concatenate((np.zeros(extra), -target))
            augmented = np.zeros((len(constraints), extra + size))
            augmented[:, extra:] = constraints
            augmented[:rows, :extra] = -np.hstack(
                [cast(np.ndarray, force_maps[index])[base] for index in free]
            )
            upper = np.concatenate((wanted, limits))
            lower = np.concatenate((wanted, np.full(len(limits), -1e30)))
            solution = self._give_way_solver.solve(hessian, linear, augmented, upper, lower, sense)
            if solution is None:
                continue
            start = 0
            for index, width in zip(free, widths, strict=True):
                y = solution[start : start + width]
                start += width
                if float(np.linalg.norm(y)) > 0.0:
                    change = force_maps[index] @ y
                    generalized = generalized + change
                    level_torques[:, index] += change
                    if given_way is not None:  # None only without levels, so never here
                        given_way[index] = True
            return generalized, self.metric * solution[extra:], given_way
        return None

    def _report(
        self,
        state,
        rotations: list[np.ndarray],
        wrench: np.ndarray,
        bounds: np.ndarray | None,
        limits: np.ndarray | None,
        active: bool,
    ) -> SupportForces:
        count = len(self.soles)
        wrenches = np.zeros((count, 6))
        ratio = np.full(count, math.nan)
        pulling = np.zeros(count, dtype=bool)
        pressure = np.full((count, 3), math.nan)
        bound_active = np.zeros(count, dtype=bool)
        slack = None if not active else limits - bounds @ wrench
        for index, (sole, rotation) in enumerate(zip(self.soles, rotations, strict=True)):
            start = self.offsets[index]
            wrenches[index, : self.dims[index]] = wrench[start : start + self.dims[index]]
            force = rotation.T @ wrenches[index, :3]
            normal = force[2]
            pulling[index] = normal < 0.0
            origin = state.frame_placement(self.frame_ids[index]).translation
            if normal > 0.0:
                ratio[index] = math.hypot(force[0], force[1]) / (sole.friction * normal)
                if sole.kind == "point":
                    pressure[index] = origin
                else:
                    moment = rotation.T @ wrenches[index, 3:]
                    # The moment about the sole's point under the frame (the module's notes).
                    sole_x = moment[0] - sole.depth * force[1]
                    sole_y = moment[1] + sole.depth * force[0]
                    local = np.array([-sole_y / normal, sole_x / normal, -sole.depth])
                    pressure[index] = origin + rotation @ local
            if slack is not None:
                rows = slice(self._bound_rows[index], self._bound_rows[index + 1])
                bound_active[index] = bool(np.any(slack[rows] < _ACTIVE_TOLERANCE))
        return SupportForces(
            wrenches=wrenches,
            friction_ratio=ratio,
            unilateral_violation=pulling,
            names=self.names,
            centre_of_pressure=pressure,
            bound_active=bound_active,
        )


# --- soles from the model's geometry --------------------------------------------------------

# A support frame within this of its sole's plane is on it (depth 0) [m].
SOLE_PLANE_TOLERANCE = 0.002
# A support frame farther than this from its sole's plane is refused: no foot's frame sits that
# far from its sole, a frame that does is not a foot's (a knee's, a shin's) [m].
MAX_SOLE_DEPTH = 0.15
# Geom vertices within this of the lowest one belong to the sole [m].
_SOLE_THICKNESS = 0.001
_ROUND = {
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
}


class SoleError(ValueError):
    """A support whose geometry is not the contact it is declared as (the message says why)."""


def support_site_and_body(mj_model, name: str) -> tuple[np.ndarray, np.ndarray, int]:
    """(position, rotation) of a support frame in its MuJoCo body, and that body's id."""
    site = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_SITE, name)
    if site >= 0:
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, mj_model.site_quat[site])
        return (
            mj_model.site_pos[site].copy(),
            rotation.reshape(3, 3),
            int(mj_model.site_bodyid[site]),
        )
    body = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_BODY, name)
    return np.zeros(3), np.eye(3), int(body)


def colliding_geoms(mj_model, body: int) -> list[int]:
    """Geoms of a body that collide with something (non-zero contype or conaffinity)."""
    return [
        geom
        for geom in range(mj_model.ngeom)
        if mj_model.geom_bodyid[geom] == body
        and (mj_model.geom_contype[geom] or mj_model.geom_conaffinity[geom])
    ]


def _geom_name(mj_model, geom: int) -> str:
    name = mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_GEOM, geom)
    return f"'{name}'" if name else f"#{geom}"


def _geom_points(mj_model, geom: int) -> np.ndarray | None:
    """A flat-faced geom's vertices in its body's coordinates (None for a round geom)."""
    kind = mj_model.geom_type[geom]
    size = mj_model.geom_size[geom]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        local = signs * size
    elif kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = mj_model.geom_dataid[geom]
        start = mj_model.mesh_vertadr[mesh]
        local = np.asarray(mj_model.mesh_vert[start : start + mj_model.mesh_vertnum[mesh]], float)
    elif kind == mujoco.mjtGeom.mjGEOM_PLANE and size[0] > 0 and size[1] > 0:
        signs = np.array([[x, y, 0.0] for x in (-1, 1) for y in (-1, 1)])
        local = signs * size
    else:
        return None
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, mj_model.geom_quat[geom])
    return mj_model.geom_pos[geom] + local @ rotation.reshape(3, 3).T


def geom_friction(mj_model, geom: int) -> float:
    """μ of a geom against the ground as MuJoCo combines them (the larger of the two), over the
    static geoms it can touch; the geom's own where nothing static is found."""
    own = float(mj_model.geom_friction[geom, 0])
    static = np.flatnonzero(mj_model.body_weldid[mj_model.geom_bodyid] == 0)
    touching = [
        float(mj_model.geom_friction[other, 0])
        for other in static.tolist()
        if (mj_model.geom_contype[other] & mj_model.geom_conaffinity[geom])
        or (mj_model.geom_contype[geom] & mj_model.geom_conaffinity[other])
    ]
    return min((max(own, floor) for floor in touching), default=own)


def _lowest_points(mj_model, geom: int, position: np.ndarray, rotation: np.ndarray):
    """A round geom's lowest points in the support frame's axes: a sphere's one, a capsule's or
    cylinder's lying along the frame's x-y plane both ends of its lowest line (None otherwise)."""
    kind = int(mj_model.geom_type[geom])
    size = mj_model.geom_size[geom]
    geom_rotation = np.zeros(9)
    mujoco.mju_quat2Mat(geom_rotation, mj_model.geom_quat[geom])
    axes = rotation.T @ geom_rotation.reshape(3, 3)
    centre = rotation.T @ (mj_model.geom_pos[geom] - position)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return (centre - np.array([0.0, 0.0, size[0]]))[None, :]
    if kind in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
        axis = axes[:, 2]
        if abs(axis[2]) > 1e-3:
            return None
        bottom = centre - np.array([0.0, 0.0, size[0]])
        return np.array([bottom - size[1] * axis, bottom + size[1] * axis])
    return None


def find_sole(
    mj_model, name: str, kind: SupportKind = "flat", friction: float | None = None
) -> Sole:
    """The contact of the support frame `name`, found from its body's colliding geoms.

    A flat support's sole is the lowest face, in the frame's axes, of its body's geoms: the
    vertices of its box, mesh or plane geoms and the lowest points of its spheres and of its
    capsules lying flat, within 1 mm of the lowest; their bounding rectangle in the frame's x-y
    plane is the footprint, which must have an area (one sphere or one capsule has none). The
    frame may lie above that face's plane (a URDF's ankle frame): the sole's depth below it is
    recorded, 0 within `SOLE_PLANE_TOLERANCE`, and at most `MAX_SOLE_DEPTH`. A point support takes
    friction from its body's geoms only.

    Raises:
        SoleError: no colliding geom; a round foot with no flat footprint for a flat support;
            a tilted face; a frame below its sole or more than `MAX_SOLE_DEPTH` above it.
    """
    position, rotation, body = support_site_and_body(mj_model, name)
    geoms = colliding_geoms(mj_model, body) if body >= 0 else []
    if not geoms:
        raise SoleError(f"support '{name}' has no colliding geom on its body to stand on")
    mu = friction
    if kind == "point":
        if mu is None:
            mu = min(geom_friction(mj_model, geom) for geom in geoms)
        return Sole("point", mu)
    candidates = []
    for geom in geoms:
        points = _geom_points(mj_model, geom)
        if points is not None:
            points = (points - position) @ rotation
        else:
            points = _lowest_points(mj_model, geom, position, rotation)
        if points is not None:
            candidates.append((geom, points))
    usable = {geom for geom, _ in candidates}
    found = ", ".join(
        f"a {_ROUND.get(int(mj_model.geom_type[geom]), 'flat-faced')} geom "
        f"{_geom_name(mj_model, geom)}"
        + ("" if geom in usable else " (its axis off the frame's x-y plane)")
        for geom in geoms
    )
    if not candidates:
        raise SoleError(
            f"support '{name}' stands on {found}, not a flat sole (a box, mesh or plane face); "
            "declare it as a point contact (type: point) to stand on it"
        )
    lowest = min(float(points[:, 2].min()) for _, points in candidates)
    sole_geoms = [
        (geom, points[points[:, 2] <= lowest + _SOLE_THICKNESS])
        for geom, points in candidates
        if points[:, 2].min() <= lowest + _SOLE_THICKNESS
    ]
    footprint = np.vstack([points for _, points in sole_geoms])
    described = ", ".join(_geom_name(mj_model, geom) for geom, _ in sole_geoms)
    low, high = footprint[:, :2].min(axis=0), footprint[:, :2].max(axis=0)
    extent = high - low
    if len(footprint) < 3 or extent.min() < 1e-3:
        if all(int(mj_model.geom_type[geom]) in _ROUND for geom, _ in sole_geoms):
            raise SoleError(
                f"support '{name}' stands on {found}, not a flat sole (a box, mesh or plane "
                "face, or round geoms whose lowest points span an area); declare it as a point "
                "contact (type: point) to stand on it"
            )
        raise SoleError(
            f"support '{name}': the lowest part of geom {described} in the frame's axes is an "
            "edge or a corner, not a face parallel to the frame's x-y plane (tilt the frame or "
            "the geom, or declare a point contact with type: point)"
        )
    if lowest > SOLE_PLANE_TOLERANCE or -lowest > MAX_SOLE_DEPTH:
        where = "above" if lowest < 0.0 else "below"
        raise SoleError(
            f"support frame '{name}' is {abs(lowest) * 1e3:.1f} mm {where} its sole (the lowest "
            f"points of geom {described}; a foot's frame is on its sole or at most "
            f"{MAX_SOLE_DEPTH * 1e3:.0f} mm above it); put the frame on the sole"
        )
    depth = 0.0 if abs(lowest) <= SOLE_PLANE_TOLERANCE else -lowest
    if mu is None:
        mu = min(geom_friction(mj_model, geom) for geom, _ in sole_geoms)
    return Sole(
        "flat",
        mu,
        (float(extent[0] / 2), float(extent[1] / 2)),
        (float((low[0] + high[0]) / 2), float((low[1] + high[1]) / 2)),
        float(depth),
    )


# --- the capture point ----------------------------------------------------------------------

GRAVITY = 9.81


def sole_corners(sole: Sole, rotation: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """World corners of a support's footprint (its rectangle; a point contact's own point) [m]."""
    if sole.kind == "point":
        return origin[None, :].copy()
    (x, y), (cx, cy) = sole.half_size, sole.centre
    local = np.array(
        [[cx + sx * x, cy + sy * y, -sole.depth] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )
    return origin + local @ rotation.T


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of 2D points, counter-clockwise (Andrew's monotone chain).

    Points are rounded to a nanometre first, so that corners that are collinear up to rounding
    (the heels of two level soles) are taken as collinear and none of the hull's corners is
    lost to a sliver; collinear points are dropped.
    """
    unique = sorted(set(map(tuple, np.round(points, 9).tolist())))
    if len(unique) < 3:
        return np.array(unique, dtype=float).reshape(-1, 2)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def chain(ordered) -> list:
        hull: list = []
        for point in ordered:
            while len(hull) >= 2 and cross(hull[-2], hull[-1], point) <= 1e-15:
                hull.pop()
            hull.append(point)
        return hull

    lower, upper = chain(unique), chain(unique[::-1])
    return np.array(lower[:-1] + upper[:-1])


def support_polygon(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, b): the support polygon, the convex hull of the corners' ground projections, as the
    half-planes n_e · x ≤ b_e of its edges (n_e outward unit normals)."""
    hull = _convex_hull(corners[:, :2])
    if len(hull) < 3:
        raise ValueError("the supports' footprint has no area: no support polygon")
    edges = np.roll(hull, -1, axis=0) - hull
    # Counter-clockwise hull: the outward normal of edge e is e rotated by −90°.
    normals = np.column_stack((edges[:, 1], -edges[:, 0]))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    return normals, np.einsum("ij,ij->i", normals, hull)


def polygon_margin(polygon: tuple[np.ndarray, np.ndarray], point: np.ndarray) -> float:
    """Signed distance [m] of a ground point to the polygon's nearest edge line (> 0 inside)."""
    normals, offsets = polygon
    return float(np.min(offsets - normals @ point[:2]))


def distance_to_edge(
    polygon: tuple[np.ndarray, np.ndarray], point: np.ndarray, direction: np.ndarray
) -> float:
    """How far [m] the ground point can move along the unit `direction` before it leaves the
    polygon (0 when it is outside already)."""
    normals, offsets = polygon
    approach = normals @ direction
    room = offsets - normals @ point[:2]
    ahead = approach > 1e-12
    return max(0.0, float(np.min(room[ahead] / approach[ahead])))


@dataclass(frozen=True)
class CaptureBound:
    """The largest push a stance absorbs without stepping, in one horizontal direction.

    With ω₀ = √(g / z_com), the instantaneous capture point ξ = x + ẋ / ω₀ must stay inside the
    support polygon: a velocity change Δv moves ξ by Δv / ω₀, so the largest is Δv = ω₀ d with d
    the distance from the CoM's ground projection to the polygon's edge along the push, and the
    largest impulse m ω₀ d.

    Attributes:
        angle: the push's direction [deg], counter-clockwise from +x (0 forwards, 90 left).
        distance: d [m].
        velocity: Δv = ω₀ d [m/s].
        impulse: m ω₀ d [N s].
    """

    angle: float
    distance: float
    velocity: float
    impulse: float


def capture_bounds(
    mass: float,
    com: np.ndarray,
    polygon: tuple[np.ndarray, np.ndarray],
    ground_height: float = 0.0,
    angles: tuple[float, ...] = tuple(range(0, 360, 45)),
) -> list[CaptureBound]:
    """The capture-point bound (`CaptureBound`) in each direction of `angles` [deg]."""
    omega = math.sqrt(GRAVITY / (com[2] - ground_height))
    bounds = []
    for angle in angles:
        direction = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
        distance = distance_to_edge(polygon, com, direction)
        bounds.append(
            CaptureBound(float(angle), distance, omega * distance, mass * omega * distance)
        )
    return bounds


__all__ = [
    "BOUND_MARGIN",
    "MIN_NORMAL_FORCE",
    "CaptureBound",
    "Sole",
    "SoleError",
    "SupportForces",
    "SupportSplit",
    "capture_bounds",
    "find_sole",
    "support_polygon",
]
