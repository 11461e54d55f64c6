"""A level's acting rows at one tick: its behaviors evaluated and stacked, with the blend
decisions of the behaviors and barrier rows that are partially active."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wbcspec.control.interface import Level
from wbcspec.state import RobotState
from wbcspec.tasks import TaskEvaluation

# Rows and behaviors interpolated at one tick at the most (the tick then costs up to 2^3 stacks
# from the first of them down); more partial activations at once enter by soft removal.
MAX_BLENDS = 3

# What a blend decides: a behavior whose schedule is partial (its name), or a barrier's row in
# its activation ramp (the behavior's name and the row).
BlendKey = str | tuple[str, int]
# Blend decisions: True fully active, False absent.
Choices = dict[BlendKey, bool]


@dataclass
class StackedLevel:
    """A level's acting rows, stacked.

    Attributes:
        jacobian, drift, command: J, J̇ v and F* of the acting rows.
        activation: per row its activation (None: every row fully active).
        sqrt_weight: √weight of the level's one behavior, or per behavior with its rows'
            `segments` (start, stop).
    """

    jacobian: np.ndarray
    drift: np.ndarray
    command: np.ndarray
    activation: np.ndarray | None
    sqrt_weight: float | list[float]
    segments: list[tuple[int, int]] | None = None


def stack_level(
    level: Level,
    state: RobotState,
    evaluations: dict[str, TaskEvaluation],
    choices: Choices,
) -> tuple[StackedLevel | None, tuple[BlendKey, float] | None]:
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
            activation, blending = decide_rows(name, activation, choices)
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
    if len(rows) == 1 and not level.rows_scaled_alone:
        sqrt_weight, jacobian, drift, command, activation = rows[0]
        return StackedLevel(jacobian, drift, command, activation, sqrt_weight), None
    activation = None
    if any(row[4] is not None for row in rows):
        activation = np.concatenate(
            [np.ones(len(row[3])) if row[4] is None else row[4] for row in rows]
        )
    segments, sqrt_weights = behavior_segments(
        [len(row[3]) for row in rows], [row[0] for row in rows], level.rows_scaled_alone
    )
    stacked = StackedLevel(
        np.vstack([row[1] for row in rows]),
        np.concatenate([row[2] for row in rows]),
        np.concatenate([row[3] for row in rows]),
        activation,
        sqrt_weights,
        segments,
    )
    return stacked, None


def behavior_segments(
    counts: list[int], sqrt_weights: list[float], rows_alone: bool
) -> tuple[list[tuple[int, int]], list[float]]:
    """The (start, stop) of each behavior's rows in a stack and its √weight; with `rows_alone`
    (`Level.rows_scaled_alone`) every row is a segment of its own, with its behavior's √weight."""
    segments: list[tuple[int, int]] = []
    weights: list[float] = []
    start = 0
    for count, sqrt_weight in zip(counts, sqrt_weights, strict=True):
        if rows_alone:
            segments += [(row, row + 1) for row in range(start, start + count)]
            weights += [sqrt_weight] * count
        else:
            segments.append((start, start + count))
            weights.append(sqrt_weight)
        start += count
    return segments, weights


def decide_rows(
    name: str, activation: np.ndarray, choices: Choices
) -> tuple[np.ndarray | None, tuple[BlendKey, float] | None]:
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
