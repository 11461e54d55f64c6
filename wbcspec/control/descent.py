"""The descent through the levels, most important first, and the blends of what enters or leaves.

Each level gets what the levels above leave: the descent carries from one level to the next the
free space Z (Z Zᵀ the projector onto the whitened directions no level above controls), its rank
while it is an orthogonal projector, and the whitened force Wᵀ Γ_<k of the levels above
(`Carried`); each level returns its diagnostics and its own whitened force (`LevelOutcome`). The
numeric steps are in `wbcspec.control.kernels`, the force law of each level in
`wbcspec.control.strategies`. With the compiled core (`wbcspec.core`) the whole descent below,
stacking and blends included, is one call of its `DescentStack` (src/core/descent.cpp, step for
step this module's), given each level's candidate rows once per tick; the numpy descent here
stays the reference (`tests/test_core.py`). Over 500 lines: `Hierarchy` holds the reference
descent and the compiled one's call side by side, so that the two read together.

**Schedule blends.** A behavior entering or leaving has a schedule activation a(t) ∈ [0, 1] (a
C² smoothstep over its blend time). Softly removing its directions as a barrier's rows are
(`wbcspec.control.kernels`) does not blend it: the level below sees them with singular values
shrunk by √(1 − c), and, being dynamically consistent, inverts them and keeps full authority over
them until √(1 − c) σ falls into the rank band, then loses it within a few ticks, so the behavior
hardly acts during the blend and the torque steps at its end. Following the intermediate desired
values of Mansard, Khatib and Kheddar (2009), the controller instead interpolates whole stacks:

    Γ(a) = (1 − a) Γ(stack without the behavior) + a Γ(stack with it fully active).

Both stacks share every level above the behavior's, which is computed once; the levels from the
behavior's down are descended twice, only while a blend is under way. What the two descents
share is not repeated: each behavior is evaluated once per tick, and each level stacked and
whitened once per tick and per blend decision on its own behaviors and rows (`Tick.stacks`), so
the levels below a blend are stacked once for all its branches; what differs, the free space the
levels above leave, is the descent's own work, in which each branch again solves its leading
exact levels together (`Hierarchy.exact_leading_levels`). Hence (i) the levels above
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
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from wbcspec import core
from wbcspec.control import kernels
from wbcspec.control.interface import ControllerSettings, Level
from wbcspec.control.stacking import MAX_BLENDS, BlendKey, Choices, StackedLevel, stack_level
from wbcspec.control.strategies import CompensatedLaw, PaperController, WhitenedLevel
from wbcspec.state import RobotState
from wbcspec.tasks import TaskEvaluation

# A Descent's products before they are made.
_NOTHING = np.zeros(0)
_NOTHING.setflags(write=False)


class CompiledDescent(Protocol):
    """The compiled core's descent (`wbcspec._core.DescentStack`, src/core/descent.hpp): the
    twin of `Hierarchy.descend` from the root, the levels' candidate rows given level by level."""

    def set_level(
        self,
        index: int,
        jacobian: np.ndarray,
        drift: np.ndarray,
        command: np.ndarray,
        activation: np.ndarray,
        behavior_rows: list[int],
        sqrt_weights: list[float],
        scheduled: list[float],
    ) -> None: ...

    def solve(
        self,
        whitening: np.ndarray,
        mass_whitening: np.ndarray,
        bias: np.ndarray,
        velocity: np.ndarray,
        damping: float,
    ) -> tuple[np.ndarray, list[tuple[int, int, int]], list[float], int]:
        """(n x (2 levels + 5) array whose columns are the levels' whitened forces, their
        generalized forces Γ_k, the free space's whitened force, Γ, Wᵀ Γ, h̃ = Wᵀ h and the free
        target; per level its dim, rank and rows dropped; per level its smallest normalized σ;
        the stacks descended)."""
        ...


@dataclass(slots=True)
class Tick:
    """What every level of one tick shares (every branch of a blend included).

    Attributes:
        state: the updated robot state.
        whitening: W with W Wᵀ = A⁻¹.
        bias_whitened: h̃ = Wᵀ h (set by `Hierarchy.solve`).
        free_target: the whitened force wanted in the space no level controls (gravity
            compensation plus joint damping), Wᵀ (h − A K_d v) (set by `Hierarchy.solve`).
        evaluations: per behavior its evaluation at this tick, filled on first use.
        zero: a read-only zero force (n), the force of a level that adds none.
        stacks: per level and the blend decisions that concern it, its stacked rows
            (`Hierarchy.stacked`): a level is stacked once per tick and decision, however many
            branches of a blend descend through it.
        whitened: per stacked level (by identity) its whitened rows, computed once.
    """

    state: RobotState
    whitening: np.ndarray
    bias_whitened: np.ndarray
    free_target: np.ndarray
    evaluations: dict[str, TaskEvaluation]
    zero: np.ndarray
    stacks: dict[tuple, tuple[StackedLevel | None, tuple[BlendKey, float] | None]] = field(
        default_factory=dict
    )
    whitened: dict[int, WhitenedLevel] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Carried:
    """What the descent carries from one level to the next.

    Attributes:
        free: Z, square root of the projector onto what the levels above leave (whitened);
            None stands for the identity before the first level.
        free_rank: while every level above controls its directions fully, Z is the orthogonal
            projector onto what they leave, and this is its rank; None once a level has
            controlled a direction in part (or when it is not known).
        whitened_force: Wᵀ Γ_<k, the force of the levels above.
    """

    free: np.ndarray | None
    free_rank: int | None
    whitened_force: np.ndarray


@dataclass(slots=True)
class LevelOutcome:
    """What one level did (`wbcspec.control.LevelDiagnostics` but the torque), and its
    whitened force Wᵀ Γ_k (n)."""

    priority: int
    dim: int
    rank: int
    dropped: int
    min_singular_value: float
    force: np.ndarray


@dataclass(slots=True)
class Descent:
    """The levels from one down: per level its outcome, and the whitened force of what no level
    controls; the stack's whitened force Wᵀ Γ is the sum of all of them.

    Attributes:
        stacks: the stacks descended (1, 2^m below m blends).
        level_forces: the outcomes' forces as the columns of one array (n x levels).
        level_torques: A W times them, per level its generalized force Γ_k (n x levels).
        generalized: Γ = Σ Γ_k + A W (free force).
        whitened_total: Wᵀ Γ.
        (The last four are made by `Hierarchy.solve` for the whole descent; empty in the
        descents of single branches.)
    """

    outcomes: list[LevelOutcome]
    free_force: np.ndarray
    stacks: int = 1
    level_forces: np.ndarray = field(default_factory=lambda: _NOTHING)
    level_torques: np.ndarray = field(default_factory=lambda: _NOTHING)
    generalized: np.ndarray = field(default_factory=lambda: _NOTHING)
    whitened_total: np.ndarray = field(default_factory=lambda: _NOTHING)


@dataclass(slots=True)
class LeadingLevels:
    """Leading exact levels solved together (`Hierarchy.exact_leading_levels`).

    Attributes:
        start: the first level the descent goes on from (empty levels after the last one done
            included).
        outcomes: the outcomes of the levels done (from the first level given on).
        carried: what the descent starts from.
    """

    start: int
    outcomes: list[LevelOutcome]
    carried: Carried


class Hierarchy:
    """The levels of a paper controller (the supports first on a floating base), descended.

    Args:
        levels: every level, in priority order.
        controller: the paper controller whose laws the levels follow.
        settings: the numerical settings (rank threshold, singular floor).
        nv: the number of generalized velocities n.
    """

    def __init__(
        self, levels: list[Level], controller: PaperController, settings: ControllerSettings, nv
    ) -> None:
        self.levels = levels
        self.controller = controller
        # Per level the names of its behaviors: the blend decisions that concern it.
        self._names = [frozenset(task.name for task in level.tasks) for level in levels]
        self.nv = nv
        self.null_space_damping = settings.null_space_damping
        threshold = settings.rank_threshold
        # Rank decisions on eigenvalues λ = σ² of the normalized Gram matrix.
        self.eigenvalue_band = kernels.eigenvalue_band(threshold)
        # λ at which the blend reaches one half: σ = √10 · threshold.
        self.eigenvalue_midpoint = 10.0 * threshold**2
        self.eigenvalue_floor = settings.singular_floor**2
        # At and above it a direction is controlled exactly: fully (above the rank band) and
        # with no floor on its singular value.
        self.exact_eigenvalue = max(self.eigenvalue_floor, self.eigenvalue_band[1])
        self.identity = np.eye(nv)
        self.identity.setflags(write=False)
        # Z once a level has taken every direction.
        self._no_freedom = np.zeros_like(self.identity)
        self._no_freedom.setflags(write=False)
        self._exact_identity = self.exact_eigenvalue * self.identity
        self._unit_minus_exact_identity = self.identity - self._exact_identity
        # The whole descent in the compiled core (`wbcspec._core.DescentStack`) in place of the
        # numpy steps of `kernels` composed below, which stay the reference (settings.core
        # "numpy").
        self._compiled: CompiledDescent | None = None
        if settings.core != "numpy":
            core.kernels(settings.core)  # a clear error when the compiled core is not built
            compiled: Any = core.compiled
            self._compiled = compiled.DescentStack(
                nv,
                compiled.Band(
                    *self.eigenvalue_band,
                    self.eigenvalue_midpoint,
                    self.eigenvalue_floor,
                    self.exact_eigenvalue,
                ),
                controller.leading_levels_together,
                [isinstance(controller.law(index), CompensatedLaw) for index in range(len(levels))],
                [level.rows_scaled_alone for level in levels],
                MAX_BLENDS,
            )
            self._no_rows = np.zeros((0, nv))
            self._no_values = np.zeros(0)

    def solve(self, tick: Tick) -> Descent:
        """Every level's outcome at this tick, the force of what no level controls and the
        torques' products (`Descent`); sets the tick's h̃ and free target."""
        if self._compiled is not None:
            return self._compiled_solve(tick)
        state = tick.state
        mass_whitening = state.mass_whitening  # A W = L, the whitening's by-product
        tick.bias_whitened = tick.whitening.T @ state.bias
        # Whatever no behavior controls: gravity compensated and damped in joint space.
        tick.free_target = (
            mass_whitening.T @ (-self.null_space_damping * state.v) + tick.bias_whitened
        )
        descent = self.descend(tick, 0, self.untouched(), {})
        # Per level its whitened force (n x levels): the torques are one product.
        level_forces = np.column_stack([outcome.force for outcome in descent.outcomes])
        descent.level_forces = level_forces
        descent.level_torques = mass_whitening @ level_forces
        descent.generalized = (
            descent.level_torques.sum(axis=1) + mass_whitening @ descent.free_force
        )
        descent.whitened_total = level_forces.sum(axis=1) + descent.free_force
        return descent

    def _compiled_solve(self, tick: Tick) -> Descent:
        """`solve` in the compiled core: every behavior whose schedule is above zero evaluated
        once, each level's candidate rows given to it as they are (its stacking under the
        blend decisions, the blends' branches and every level's step are the core's)."""
        assert self._compiled is not None
        state, evaluations = tick.state, tick.evaluations
        time = state.time
        descent = self._compiled
        for index, level in enumerate(self.levels):
            parts: list[TaskEvaluation] = []
            rows: list[int] = []
            sqrt_weights: list[float] = []
            schedules: list[float] = []
            for task in level.tasks:
                scheduled = task.activation(time)
                if scheduled <= 0.0:
                    continue
                name = task.name
                evaluation = evaluations.get(name)
                if evaluation is None:
                    evaluation = evaluations[name] = task.evaluate(state)
                parts.append(evaluation)
                rows.append(len(evaluation.command))
                sqrt_weights.append(math.sqrt(task.weight))
                schedules.append(scheduled)
            if not parts:
                empty = self._no_values
                descent.set_level(index, self._no_rows, empty, empty, empty, [], [], [])
                continue
            if len(parts) == 1:
                (part,) = parts
                descent.set_level(
                    index,
                    part.jacobian,
                    part.drift,
                    part.command,
                    self._no_values if part.activation is None else part.activation,
                    rows,
                    sqrt_weights,
                    schedules,
                )
                continue
            activations = [
                np.ones(count) if part.activation is None else part.activation
                for part, count in zip(parts, rows, strict=True)
            ]
            descent.set_level(
                index,
                np.vstack([part.jacobian for part in parts]),
                np.concatenate([part.drift for part in parts]),
                np.concatenate([part.command for part in parts]),
                np.concatenate(activations),
                rows,
                sqrt_weights,
                schedules,
            )
        packed, counts, smallest, stacks = descent.solve(
            tick.whitening,
            state.mass_whitening,
            state.bias,
            state.v,
            self.null_space_damping,
        )
        # Views of the one array the core returns (its columns: `DescentStack.solve`'s binding).
        levels = len(self.levels)
        forces = packed[:, :levels]
        level_torques = packed[:, levels : 2 * levels]
        free_force = packed[:, 2 * levels]
        generalized = packed[:, 2 * levels + 1]
        whitened_total = packed[:, 2 * levels + 2]
        tick.bias_whitened = packed[:, 2 * levels + 3]
        tick.free_target = packed[:, 2 * levels + 4]
        outcomes = [
            LevelOutcome(level.priority, dim, rank, dropped, least, forces[:, index])
            for index, (level, (dim, rank, dropped), least) in enumerate(
                zip(self.levels, counts, smallest, strict=True)
            )
        ]
        return Descent(
            outcomes, free_force, stacks, forces, level_torques, generalized, whitened_total
        )

    def untouched(self) -> Carried:
        """What the first level starts from: everything free, no force."""
        return Carried(None, self.nv, np.zeros(self.nv))

    def stacked(
        self, tick: Tick, index: int, choices: Choices
    ) -> tuple[StackedLevel | None, tuple[BlendKey, float] | None]:
        """The level's acting rows under the blend decisions `choices` (`stack_level`), once
        per tick for each set of decisions that concern the level.

        A level's stack depends on `choices` only through the decisions on its own behaviors
        and rows and, when one of them is undecided, on whether another blend may begin
        (fewer than `MAX_BLENDS` decided): the levels below a blend are stacked once for all
        its branches.
        """
        if choices:
            names = self._names[index]
            decided = frozenset(
                (key, choice)
                for key, choice in choices.items()
                if (key if isinstance(key, str) else key[0]) in names
            )
            key = (index, decided, len(choices) < MAX_BLENDS)
        else:
            key = (index, frozenset(), True)
        result = tick.stacks.get(key)
        if result is None:
            result = stack_level(self.levels[index], tick.state, tick.evaluations, choices)
            tick.stacks[key] = result
        return result

    def whitened(self, tick: Tick, stacked: StackedLevel) -> WhitenedLevel:
        """The stacked level's whitened rows, once per tick (`WhitenedLevel.of`)."""
        whitened = tick.whitened.get(id(stacked))
        if whitened is None:
            whitened = WhitenedLevel.of(stacked, tick.whitening)
            tick.whitened[id(stacked)] = whitened
        return whitened

    def exact_leading_levels(
        self, tick: Tick, start: int, carried: Carried, choices: Choices
    ) -> LeadingLevels:
        """The levels from `start` on that are controlled exactly, solved together
        (`kernels.exact_leading_levels`); none when the first of them is not exact.

        Args:
            carried: what the levels above leave, an orthogonal projector (its rank known).
            choices: the blend decisions of the branch.
        """
        free_rank = carried.free_rank
        nothing = LeadingLevels(start, [], carried)
        if free_rank is None or free_rank == 0:
            return nothing
        # The levels with rows, and their indices; an empty level on the way is done as it is.
        stacks: list[StackedLevel] = []
        indices: list[int] = []
        empty: dict[int, LevelOutcome] = {}
        rows = 0
        for index in range(start, len(self.levels)):
            stacked, blending = self.stacked(tick, index, choices)
            if stacked is None and blending is None:
                empty[index] = LevelOutcome(self.levels[index].priority, 0, 0, 0, 0.0, tick.zero)
                continue
            if blending is not None or stacked is None or stacked.activation is not None:
                break
            rows += len(stacked.command)
            if rows > free_rank:
                break
            stacks.append(stacked)
            indices.append(index)
        if not stacks:
            return nothing
        whitened_jacobian = (
            stacks[0].jacobian if len(stacks) == 1 else np.vstack([s.jacobian for s in stacks])
        ) @ tick.whitening
        row_scales: list[float] = []
        starts, first = [], 0
        for stacked in stacks:
            stop = first + len(stacked.command)
            scale = kernels.row_scale(
                whitened_jacobian[first:stop], stacked.sqrt_weight, stacked.segments
            )
            if isinstance(scale, np.ndarray):  # per row: the level's behaviors have segments
                row_scales += scale.tolist()
            else:
                row_scales += [scale] * (stop - first)
            starts.append(first)
            first = stop
        # Before any level (Z = I, no force above) the targets are written without the force
        # above, as the level-by-level descent writes a first level's.
        above = carried.free is not None
        exact = kernels.exact_leading_levels(
            whitened_jacobian,
            np.array(row_scales),
            starts,
            np.concatenate([s.command for s in stacks]),
            np.concatenate([s.drift for s in stacks]),
            tick.bias_whitened,
            self.exact_eigenvalue,
            carried.free,
            carried.whitened_force if above else None,
        )
        if exact is None:
            return nothing
        done = exact.count
        # The descent goes on from the first level not done (empty levels after it included).
        end = indices[done - 1] + 1
        done_outcomes = dict(empty)
        for column, (index, stacked) in enumerate(zip(indices[:done], stacks, strict=False)):
            dim = len(stacked.command)
            priority = self.levels[index].priority
            force = exact.forces[:, column]
            done_outcomes[index] = LevelOutcome(
                priority, dim, dim, 0, exact.smallest[column], force
            )
        # Every level from `start` to `end` is empty or done.
        outcomes = [done_outcomes[index] for index in range(start, end)]
        directions = exact.directions
        free = (self.identity if carried.free is None else carried.free) - directions.T @ directions
        force = exact.forces.sum(axis=1)
        if above:
            force = carried.whitened_force + force
        return LeadingLevels(end, outcomes, Carried(free, free_rank - len(directions), force))

    def descend(self, tick: Tick, start: int, carried: Carried, choices: Choices) -> Descent:
        """The levels from `start` (an index of `levels`) down, from what the levels above left.

        Args:
            tick: what every level of this tick shares.
            start: index of the first level to evaluate.
            carried: the free space and force the levels above leave.
            choices: behaviors and rows whose activation is partial, decided: True fully
                active, False absent.
        """
        outcomes: list[LevelOutcome] = []
        if self.controller.leading_levels_together:
            leading = self.exact_leading_levels(tick, start, carried, choices)
            outcomes += leading.outcomes
            start, carried = leading.start, leading.carried
        for index in range(start, len(self.levels)):
            stacked, blending = self.stacked(tick, index, choices)
            if blending is not None:
                # Γ(a) = (1 − a) Γ(stack without the behavior) + a Γ(stack with it fully
                # active); the levels above are common to both and already computed.
                name, activation = blending
                absent = self.descend(tick, index, carried, {**choices, name: False})
                present = self.descend(tick, index, carried, {**choices, name: True})
                for with_it, without in zip(present.outcomes, absent.outcomes, strict=True):
                    # The diagnostics of the stack with the behavior, its share of the force.
                    with_it.force = with_it.force * activation + (1.0 - activation) * without.force
                    outcomes.append(with_it)
                free_force = (
                    activation * present.free_force + (1.0 - activation) * absent.free_force
                )
                return Descent(outcomes, free_force, absent.stacks + present.stacks)
            outcome, carried = self._level(tick, index, stacked, carried)
            outcomes.append(outcome)
        free_force = kernels.free_space_force(
            carried.free, carried.free_rank, tick.free_target, carried.whitened_force
        )
        return Descent(outcomes, free_force)

    def _level(
        self, tick: Tick, index: int, stacked: StackedLevel | None, carried: Carried
    ) -> tuple[LevelOutcome, Carried]:
        """One level's outcome, and what it leaves to the levels below."""
        level = self.levels[index]
        if stacked is None:
            return LevelOutcome(level.priority, 0, 0, 0, 0.0, tick.zero), carried
        dim = len(stacked.command)
        free, free_rank = carried.free, carried.free_rank
        if free_rank == 0:
            # The levels above have taken every direction.
            return LevelOutcome(level.priority, dim, 0, dim, 0.0, tick.zero), carried
        whitened = self.whitened(tick, stacked)
        projected = whitened.scaled_jacobian if free is None else whitened.scaled_jacobian @ free
        law = self.controller.law(index)
        if free_rank is not None and dim > free_rank and stacked.activation is None:
            normal = kernels.fills_free_space(
                projected, free, self._exact_identity, self._unit_minus_exact_identity
            )
            if normal is not None:
                force = law.fill_force(
                    whitened, projected, normal, carried.whitened_force, tick.bias_whitened
                )
                outcome = LevelOutcome(level.priority, dim, free_rank, dim - free_rank, 0.0, force)
                return outcome, Carried(self._no_freedom, 0, carried.whitened_force + force)
        directions = kernels.level_directions(
            projected, stacked.activation, self.eigenvalue_band, self.eigenvalue_floor
        )
        kept = directions.kept
        if kept is None:
            return self._outcome(level, dim, directions.eigenvalues, None, tick.zero), carried
        force = law.directions_force(
            whitened, projected, directions, carried.whitened_force, tick.bias_whitened
        )
        # An orthogonal projector Z leaves the directions it spans unchanged (Z B̂ᵀ = B̂ᵀ); a Z
        # that a level before has controlled in part does not.
        projector = free is None or free_rank is not None
        if not projector:
            assert free is not None
            force = free @ force
        free = kernels.remove_directions(free, self.identity, directions, projector)
        if kept.controlled is not None:
            free_rank = None
        elif free_rank is not None:
            free_rank -= len(kept.eigenvalues)
        outcome = self._outcome(level, dim, directions.eigenvalues, kept.controlled, force)
        return outcome, Carried(free, free_rank, carried.whitened_force + force)

    def _outcome(
        self,
        level: Level,
        dim: int,
        eigenvalues: np.ndarray,
        controlled: np.ndarray | None,
        force: np.ndarray,
    ) -> LevelOutcome:
        """A level's diagnostics from its eigenvalues.

        Args:
            eigenvalues: of the level's normalized Gram matrix, ascending.
            controlled: per kept direction its controlled fraction; None when every kept
                direction (eigenvalue above the band's low end) is fully controlled.
            force: its whitened force.
        """
        # Ascending eigenvalues: counts above a value are one bisection (of a short list).
        values = eigenvalues.tolist()
        count = len(values)
        if controlled is None:
            rank = count - bisect.bisect_right(values, self.eigenvalue_band[0])
        else:
            rank = int(np.count_nonzero(controlled >= 0.5))
        # Uncontrollable directions are decided by the rank blend alone: a barrier outside its
        # zone is inactive, not shadowed.
        controllable = count - bisect.bisect_left(values, self.eigenvalue_midpoint)
        smallest = math.sqrt(max(values[0], 0.0)) if count else 0.0
        return LevelOutcome(level.priority, dim, rank, dim - controllable, smallest, force)
