"""Contact wrenches a floating base can get from its supports: admissible, and realized by priority.

The stack's generalized force Γ is realized by actuator torques and support wrenches,
Γ = Sᵀ τ + J_sᵀ f. The base rows, J_s,baseᵀ f = Γ_base, fix the net wrench on the robot; with two
flat feet 12 wrench components meet 6 equations, so 6 internal wrenches are free to choose.

Over 500 lines: one class, `SupportSplit`, whose three solves (the nearest admissible wrench,
the levels' giving way, the base rows in least squares) share its per-support rows and
workspaces; split apart they would pass all of them around.

**Admissible wrench.** Per support its rows G f ≤ g (friction, unilateral, centre of pressure,
yaw), in its sole's axes: `wbcspec.control.soles`.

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
from typing import cast

import daqp
import eigenpy
import numpy as np

from wbcspec.control.soles import (
    GRAVITY,
    MIN_NORMAL_FORCE,
    Sole,
    local_corners,
    polygon_margin,
    support_frame_id,
    support_polygon,
    support_soles,
)
from wbcspec.core import DEFAULT_CORE, CoreName, compiled, kernels

# Weight of the tangential forces and yaw moments in the wrench's cost.
TANGENTIAL_WEIGHT = 0.0
# The cost of a level's giving way grows by this factor per level up (the lowest gives way
# first), over at most this many levels, so that the QP keeps its conditioning.
_GIVE_WAY_STEP = 100.0
_GIVE_WAY_LEVELS = 4
# A bound counts as active when the planned wrench is within this of it [N, N m].
_ACTIVE_TOLERANCE = 1e-6

_WORLD_AXES = np.eye(3)
_WORLD_AXES.setflags(write=False)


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
        core: the implementation of the least-norm split (`wbcspec.core`).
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
        core: CoreName = DEFAULT_CORE,
    ) -> None:
        self.soles = soles
        # The compiled least-norm split; None: numpy's, below.
        self._least_norm = kernels(core).least_norm_wrench if core == "compiled" else None
        # The compiled levels' directions and force maps (`wbcspec._core.level_directions`);
        # None: numpy's, `_level_directions`.
        self._compiled_directions = (
            getattr(compiled, "level_directions", None) if core == "compiled" else None
        )
        # The compiled support polygon's margin (`wbcspec._core.support_margin`); None: numpy's,
        # `polygon_margin(support_polygon(...))`.
        self._support_margin = (
            getattr(compiled, "support_margin", None) if core == "compiled" else None
        )
        self.frame_ids = frame_ids
        # Per support its rows of the footprint and a flat sole's corners in its frame's axes
        # (`sole_corners`; None for a point contact, whose footprint is its point).
        self._corner_rows: list[tuple[int, int, np.ndarray | None]] = []
        for sole in soles:
            start = self._corner_rows[-1][1] if self._corner_rows else 0
            local = None if sole.kind == "point" else local_corners(sole)
            count = 1 if local is None else len(local)
            self._corner_rows.append((start, start + count, local))
        self._corner_count = self._corner_rows[-1][1] if self._corner_rows else 0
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
        # G_l blockdiag over the supports: the bounds on the stacked wrenches in their soles'
        # axes, the same at every state (the world's G of `_world_bounds` is made only when a
        # bound acts).
        self._local_bounds = np.zeros((self._bound_rows[-1], self.offsets[-1]))
        for index, (local, _) in enumerate(self._local):
            rows = slice(self._bound_rows[index], self._bound_rows[index + 1])
            self._local_bounds[rows, self.offsets[index] : self.offsets[index + 1]] = local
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
        self._sense_cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._hessian_cache: dict[tuple[int, ...], np.ndarray] = {}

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
            settings.core,
        )

    def footprint(self, state) -> np.ndarray:
        """World corners of every support's footprint at the state (`sole_corners`: a flat
        sole's corners o + c R ᵀ, a point contact's own point) [m]."""
        corners = np.empty((self._corner_count, 3))
        for (start, stop, local), frame in zip(self._corner_rows, self.frame_ids, strict=True):
            origin = state.frame_translation(frame)
            if local is None:
                corners[start] = origin
            else:
                block = corners[start:stop]
                np.matmul(local, state.frame_rotation(frame).T, out=block)
                block += origin
        return corners

    def capture_point(self, state) -> tuple[np.ndarray, float]:
        """(ξ, its margin [m]): the instantaneous capture point ξ = x + ẋ / ω₀ on the ground
        (ω₀ = √(g / z), z the CoM's height above the supports), and its signed distance to the
        nearest edge of the supports' polygon (> 0 inside; `polygon_margin`)."""
        footprint = self.footprint(state)
        ground = float(footprint[:, 2].mean())
        x, y, z = state.com.tolist()
        speed_x, speed_y, _ = state.com_velocity.tolist()
        omega = math.sqrt(GRAVITY / max(z - ground, 1e-3))
        capture = np.array([x + speed_x / omega, y + speed_y / omega, ground])
        if self._support_margin is not None:
            margin = self._support_margin(footprint, capture)
            if not math.isnan(margin):
                return capture, margin
        # The reference, and its error for a footprint with no area.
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
        scaled = None
        if self._least_norm is not None:
            held, wrench = self._least_norm(
                support_jacobian[:, base], self.metric, generalized[base]
            )
        if self._least_norm is None or not held:
            scaled = support_jacobian[:, base].T * self.metric
            gram = eigenpy.LLT(scaled @ scaled.T)
            wrench = self.metric * (scaled.T @ gram.solve(generalized[base]))
        rotations = self._contact_axes(state)
        active = False
        given_way = None
        local = self._in_sole_axes(rotations, wrench)
        if self.bounded and np.any(self._local_bounds @ local > self._limits):
            active = True
            if scaled is None:
                scaled = support_jacobian[:, base].T * self.metric
            bounds, limits = self._world_bounds(rotations), self._limits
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
            local = self._in_sole_axes(rotations, wrench)
        torque = generalized - support_jacobian.T @ wrench
        torque[base] = 0.0
        forces = self._report(state, rotations, wrench, local, active)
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
        return self._report(state, rotations, wrench, self._in_sole_axes(rotations, wrench), True)

    def _contact_axes(self, state) -> list[np.ndarray]:
        """Per support the axes its bounds are taken in: a sole's frame (its normal the frame's
        z), the world's for a point contact (the floor's normal, whatever the frame's tilt)."""
        return [
            _WORLD_AXES if sole.kind == "point" else state.frame_rotation(frame)
            for sole, frame in zip(self.soles, self.frame_ids, strict=True)
        ]

    def _in_sole_axes(self, rotations: list[np.ndarray], wrench: np.ndarray) -> np.ndarray:
        """The stacked world wrenches in their supports' axes: [Rᵀ f; Rᵀ m] per support."""
        local = np.empty_like(wrench)
        for index, rotation in enumerate(rotations):
            start, stop = self.offsets[index], self.offsets[index + 1]
            transposed = rotation.T
            local[start : start + 3] = transposed @ wrench[start : start + 3]
            if stop - start == 6:
                local[start + 3 : stop] = transposed @ wrench[start + 3 : stop]
        return local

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

    def _directions_and_force_maps(
        self, state, jacobians: list[np.ndarray | None]
    ) -> tuple[list[np.ndarray | None], list[np.ndarray | None]]:
        """Per level (the supports first, theirs None) Q_k of `_level_directions` and its force
        map A W Q_kᵀ; from the compiled core when it is built (the same spans: its Q_k may
        differ from numpy's by a rotation within the level, which changes neither the QP's
        cost ‖y_k‖² nor its solution's force A W Q_kᵀ y_k)."""
        if self._compiled_directions is not None:
            size = state.whitening.shape[0]
            compiled_rows, compiled_maps = self._compiled_directions(
                state.whitening,
                state.mass_whitening,
                [np.zeros((0, size)) if jacobian is None else jacobian for jacobian in jacobians],
            )
            directions: list[np.ndarray | None] = [
                rows_k if index and len(rows_k) else None
                for index, rows_k in enumerate(compiled_rows)
            ]
            force_maps: list[np.ndarray | None] = [
                map_k if index and map_k.shape[1] else None
                for index, map_k in enumerate(compiled_maps)
            ]
            return directions, force_maps
        directions = self._level_directions(state, jacobians)
        force_maps = [
            None if rows_k is None else state.mass_whitening @ rows_k.T for rows_k in directions
        ]
        return directions, force_maps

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
        sense, free_below = self._senses(rows, len(limits))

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

    def _senses(self, equalities: int, bounds: int) -> tuple[np.ndarray, np.ndarray]:
        """(daqp's constraint senses, equalities first; the bounds' free lower side), made once
        per shape; copies, as daqp may keep the arrays it is given."""
        key = (equalities, bounds)
        cached = self._sense_cache.get(key)
        if cached is None:
            sense = np.zeros(equalities + bounds, dtype=np.int32)
            sense[:equalities] = 5
            cached = (sense, np.full(bounds, -1e30))
            self._sense_cache[key] = cached
        return cached[0].copy(), cached[1].copy()

    def _give_way_hessian(self, widths: tuple[int, ...]) -> np.ndarray:
        """The giving way's Hessian blockdiag(c_j I (per free level, the lowest first in the
        variables' order of `_give_way`), the wrench's cost), for the free levels' widths; made
        once per widths (it depends on nothing else), given as a copy."""
        hessian = self._hessian_cache.get(widths)
        if hessian is None:
            weights = np.concatenate(
                [
                    np.full(width, _GIVE_WAY_STEP ** min(position, _GIVE_WAY_LEVELS))
                    for position, width in zip(range(len(widths) - 1, -1, -1), widths, strict=True)
                ]
            )
            extra = len(weights)
            size = len(self._cost)
            hessian = np.zeros((extra + size, extra + size))
            hessian[np.arange(extra), np.arange(extra)] = weights
            hessian[extra:, extra:] = self._cost
            self._hessian_cache[widths] = hessian
        return hessian.copy()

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
        directions, force_maps = self._directions_and_force_maps(state, jacobians)
        levels = [index for index in range(1, len(directions)) if directions[index] is not None]
        size = len(target)
        wanted = generalized[base]
        upper = np.concatenate((wanted, limits))
        lower = np.concatenate((wanted, self._senses(rows, len(limits))[1]))
        for first in range(len(levels) - 1, -1, -1):
            free = levels[first:]
            # `levels`: the levels that have directions (and so force maps).
            widths = [len(cast(np.ndarray, directions[index])) for index in free]
            extra = sum(widths)
            hessian = self._give_way_hessian(tuple(widths))
            linear = np.concatenate((np.zeros(extra), -target))
            augmented = np.zeros((len(constraints), extra + size))
            augmented[:, extra:] = constraints
            augmented[:rows, :extra] = -np.hstack(
                [cast(np.ndarray, force_maps[index])[base] for index in free]
            )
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
        local: np.ndarray,
        active: bool,
    ) -> SupportForces:
        """The wrenches' report, from the stacked world wrenches and the same in their supports'
        axes (`_in_sole_axes`); `active`: whether a bound shaped them (each support's bounds
        are then checked for activity)."""
        count = len(self.soles)
        wrenches = np.zeros((count, 6))
        ratio = np.full(count, math.nan)
        pulling = np.zeros(count, dtype=bool)
        pressure = np.full((count, 3), math.nan)
        bound_active = np.zeros(count, dtype=bool)
        slack = None if not active else self._limits - self._local_bounds @ local
        offsets, dims = self.offsets, self.dims
        for index, (sole, rotation) in enumerate(zip(self.soles, rotations, strict=True)):
            start = offsets[index]
            wrenches[index, : dims[index]] = wrench[start : start + dims[index]]
            fx, fy, normal = local[start : start + 3].tolist()
            pulling[index] = normal < 0.0
            if normal > 0.0:
                origin = state.frame_translation(self.frame_ids[index])
                ratio[index] = math.hypot(fx, fy) / (sole.friction * normal)
                if sole.kind == "point":
                    pressure[index] = origin
                else:
                    mx, my = local[start + 3 : start + 5].tolist()
                    # The moment about the sole's point under the frame (the module's notes).
                    sole_x = mx - sole.depth * fy
                    sole_y = my + sole.depth * fx
                    at = np.array([-sole_y / normal, sole_x / normal, -sole.depth])
                    pressure[index] = origin + rotation @ at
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
