"""A sequence's checks before it runs: per phase, its stack at the initial state against the
robot (conditions that need the robot, behaviors a phase fully shadows, blends), and how each
phase ends, in words (`wbc check`).
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np

from wbcspec.behavior_file.phases import END, resolve, transitions
from wbcspec.controller import MAX_BLENDS, Level, PrioritizedController
from wbcspec.errors import Diagnostic, SpecError, in_file_order, unknown_name_message
from wbcspec.sequence import BehaviorSlot, slot_names
from wbcspec.state import RobotState
from wbcspec.trajectories import MinimumJerk, Schedule


def check_sequence(compiled, controller: PrioritizedController) -> None:
    """Per phase, the compiled stack at the initial state (`compiled.phase_summaries`) and its
    warnings; errors for conditions that need the robot.

    Raises:
        SpecError: a contact on an unknown body, a push condition that cannot hold (a fixed
            base, no push scheduled), a tolerance on a behavior its phase's stack fully
            shadows at the initial state.
    """
    from wbcspec.behavior_file.compiler import _error, _summarize

    spec, document, robot = compiled.spec, compiled.document, compiled.robot
    resolved = resolve(spec)
    locations = {version.task_name: version.loc for version in resolved.versions}
    errors: list[Diagnostic] = []
    for p, phase in enumerate(spec.phases):
        for k, exit_ in enumerate(phase.until):
            loc = ("phases", p, "until", k, exit_.kind)
            if exit_.kind == "contact" and exit_.contact.body not in robot.body_names:
                message = unknown_name_message("body", exit_.contact.body, robot.body_names)
                errors.append(_error(document, (*loc, "body"), message))
            if exit_.kind == "push_absorbed":
                if not robot.floating:
                    message = "a push is absorbed by a floating base only (base: floating)"
                    errors.append(_error(document, loc, message))
                elif not spec.pushes:
                    message = "no push is scheduled under 'pushes': this condition can never hold"
                    errors.append(_error(document, loc, message))
    slots = slot_names(resolved)
    by_name = {task.name: cast(BehaviorSlot, task) for task in controller.tasks}  # the slots
    locations = {slots[name]: loc for name, loc in reversed(locations.items())}
    for p, (phase, stack) in enumerate(zip(spec.phases, resolved.stacks, strict=True)):
        names = []
        for version in stack.values():
            slot = slots[version.task_name]
            by_name[slot].select(version.task_name, 0.0, None, 0.0)
            names.append(slot)
            locations[slot] = version.loc
        summary, warnings = _summarize(
            _sub_controller(controller, names), compiled, locations, phase.name
        )
        compiled.phase_summaries.append((phase.name, summary))
        if p == 0:
            compiled.summary = summary
        compiled.warnings.extend(warnings)
        for k, exit_ in enumerate(phase.until):
            if exit_.kind != "error_below":
                continue
            slot = slots[stack[exit_.error_below.behavior].task_name]
            row = next(row for row in summary if slot in row.behaviors)
            if row.shadowed != "fully":
                warning = _unreachable_part(compiled, controller, names, slot, exit_, phase, p, k)
                if warning is not None:
                    compiled.warnings.append(warning)
                continue
            if row.shadowed == "fully":
                errors.append(
                    _error(
                        document,
                        ("phases", p, "until", k, "error_below", "tolerance"),
                        f"can never hold: in phase '{phase.name}' priority {row.priority} "
                        f"({', '.join(row.behaviors)}) is fully shadowed by higher levels at "
                        f"the initial state (rank 0 of {row.dim}), so the error of "
                        f"'{exit_.error_below.behavior}' stays where they leave it",
                    )
                )
    compiled.warnings.extend(_blend_warnings(spec, resolved, slots, document))
    if errors:
        raise SpecError(str(compiled.path), in_file_order(errors))


# Singular values of a level's task-consistent Jacobian below this fraction of its largest are
# directions the levels above take (for the linearized reach of a condition's goal).
REACH_RANK_FRACTION = 1e-3


def _unreachable_part(compiled, controller, names, slot_name, exit_, phase, p, k):
    """A warning when, at the initial state and to first order, more of the behavior's goal
    error than the tolerance lies in directions the levels above take.

    With J the behavior's Jacobian, W the mass whitening (W Wᵀ = A⁻¹) and Z an orthonormal basis
    of the null space of the levels above (supports included) in whitened coordinates, the
    behavior can move along the range of B = J W Z; the part of its goal error e (its error at
    the end of its target: the last waypoint, or the set-point) outside that range is
    ‖(I − U Uᵀ) e‖, U the left singular vectors of B with σ above `REACH_RANK_FRACTION` σ_max.
    """
    from wbcspec.behavior_file.compiler import _error
    from wbcspec.units import display_scale, display_unit

    robot = compiled.robot
    slots = {task.name: task for task in controller.tasks}
    slot = slots[slot_name]
    task = slot.version
    priority = next(level.priority for level in controller.levels if slot in level.tasks)
    state = RobotState(robot)
    end = 0.0
    if isinstance(task.target, MinimumJerk):
        end = float(task.target.times[-1])
    task.reset()
    task.schedule = Schedule(start=0.0)
    state.update(compiled.initial_q, compiled.initial_v, end)
    evaluation = task.evaluate(state)
    goal = evaluation.error
    above = [support.evaluate(state).jacobian for support in controller.supports]
    for level in controller.levels:
        if level.priority >= priority:
            break
        for other in level.tasks:
            if other.name not in names:
                continue
            other_evaluation = other.evaluate(state)
            jacobian = other_evaluation.jacobian
            if other_evaluation.activation is not None:
                jacobian = jacobian[other_evaluation.activation > 0.0]
            above.append(jacobian)
    whitening = state.whitening
    free = np.eye(robot.nv)
    if above:
        stacked = np.vstack(above) @ whitening
        _, values, right = np.linalg.svd(stacked)
        rank = int(np.count_nonzero(values > REACH_RANK_FRACTION * values[0])) if values.size else 0
        free = right[rank:].T
    reach = evaluation.jacobian @ whitening @ free
    if reach.size == 0:
        return None
    left, values, _ = np.linalg.svd(reach, full_matrices=False)
    controlled = left[:, values > REACH_RANK_FRACTION * max(values[0], 1e-300)]
    residual = float(np.linalg.norm(goal - controlled @ (controlled.T @ goal)))
    tolerance = exit_.error_below.tolerance
    if residual <= tolerance:
        return None
    scale, unit = display_scale(task.unit), display_unit(task.unit)
    return _error(
        compiled.document,
        ("phases", p, "until", k, "error_below", "tolerance"),
        f"may never hold: in phase '{phase.name}', {residual * scale:.3g} {unit} of the goal "
        f"error of '{exit_.error_below.behavior}' ({np.linalg.norm(goal) * scale:.3g} {unit} "
        "at the initial state) lies in directions the levels above take, more than the "
        f"tolerance {tolerance * scale:.3g} {unit} (to first order)",
        "warning",
    )


def _blend_warnings(spec, resolved, slots: dict[str, str], document) -> list[Diagnostic]:
    """A warning for each transition that adds and removes more behaviors at once than the
    controller interpolates (`MAX_BLENDS`): the others enter or leave by soft removal, whose
    torque can step at the blend's end (cross-fades of a changed behavior do not count)."""
    from wbcspec.behavior_file.compiler import _error

    members = [{slots[v.task_name] for v in stack.values()} for stack in resolved.stacks]
    warnings = []
    for source, edges in enumerate(transitions(spec)):
        for target, _ in edges:
            if target is None:
                continue
            changing = len(members[source] ^ members[target])
            if changing > MAX_BLENDS and spec.phases[target].blend > 0.0:
                warnings.append(
                    _error(
                        document,
                        ("phases", target, "name"),
                        f"entering phase '{spec.phases[target].name}' from "
                        f"'{spec.phases[source].name}' blends {changing} behaviors in or out at "
                        f"once; the controller interpolates {MAX_BLENDS} at a time and lets the "
                        "others in or out by soft removal, whose torque can step at the blend's "
                        "end (split the change over two phases)",
                        "warning",
                    )
                )
    return warnings


def _sub_controller(controller: PrioritizedController, names: list[str]) -> PrioritizedController:
    """The controller with only the named tasks (the same task objects)."""
    keep = set(names)
    levels = [
        Level(level.priority, [task for task in level.tasks if task.name in keep])
        for level in controller.levels
    ]
    return PrioritizedController(
        controller.robot,
        [level for level in levels if level.tasks],
        controller.controller,
        supports=controller.supports,
        settings=controller.settings,
    )


def describe_exits(spec: Any, index: int) -> str:
    """How phase ``index`` ends and where each way out leads, in words, for `wbc check`."""
    phase = spec.phases[index]
    edges = transitions(spec)[index]
    parts = []
    for exit_, (target, _) in zip(phase.until, edges, strict=False):
        condition = exit_.condition
        if exit_.kind == "elapsed":
            text = f"after {condition:g} s"
        elif exit_.kind == "error_below":
            text = f"{condition.behavior} error < {condition.tolerance:g}"
        elif exit_.kind == "speed_below":
            text = f"{condition.behavior} speed < {condition.bound:g}"
        elif exit_.kind == "contact":
            text = f"contact {condition.event} on {condition.body}"
        else:
            text = f"push absorbed (capture-point margin ≥ {condition.margin:g} m)"
        if exit_.kind != "elapsed" and exit_.dwell > 0:
            text += f" for {exit_.dwell:g} s"
        parts.append(f"{text} → {END if target is None else spec.phases[target].name}")
    if phase.timeout is not None:
        target = edges[-1][0]
        branch = END if target is None else spec.phases[target].name
        parts.append(f"timeout {phase.timeout.after:g} s → {branch} (failed)")
    return "; ".join(parts) if parts else "runs to the end"
