"""Sequences of phases in a behavior file: their schema, what each phase's stack holds, and the
checks that need no robot.

A file's `behaviors` are the stack the sequence starts from; each phase, in the order listed,
removes, changes and adds behaviors relative to the phase listed before it (the first phase
relative to `behaviors`), so every phase's stack is known before the run, whichever phase the
run comes from. A phase ends on the first of its `until` exits that holds (elapsed time, a
behavior's error or speed below a bound for a dwell time, a contact made or lost, a push
absorbed) and goes to that exit's `then` (default: the next phase listed; after the last one,
the sequence ends); a `timeout` ends it as a failure and goes to its own branch. The runtime is
`wbcspec.sequence`.

Every version of a behavior (its spec in `behaviors`, or as a phase changes or adds it again)
is a `Version`, named after the behavior for the first and ``name@phase`` for later ones. The
run groups a behavior's versions of one priority into one task of the controller
(`wbcspec.sequence.BehaviorSlot`): a change of target, gains or weight cross-fades inside it,
while a behavior added, removed or moved to another priority enters or leaves with the
controller's schedule blends, over the new phase's `blend` time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from pydantic import Field, FiniteFloat, ValidationError

from wbcspec.behavior_file import messages

# `AnyGains` and `Behavior` are tagged unions, built at run time (see `_tagged_union`).
# pyright: reportInvalidTypeForm=false
from wbcspec.behavior_file.schema import Behavior
from wbcspec.behavior_file.yaml_source import YamlPath
from wbcspec.errors import quoted, unknown_name_message
from wbcspec.tasks.fields import Name, NonNegative, Positive, Problem, _Model
from wbcspec.tasks.registry import behavior_type
from wbcspec.tasks.spec import BehaviorBase
from wbcspec.tasks.targets import AnyGains

END = "end"
"""The `then` of an exit that ends the sequence (no phase may take this name)."""

_PHASE_NAME = r"^[A-Za-z_][A-Za-z0-9_\-]*$"


class ErrorBelow(_Model):
    """Holds while a behavior's error (the norm of its error vector) is below a tolerance."""

    behavior: Name = Field(description="Name of a behavior of the phase's stack.")
    tolerance: Positive = Field(description="Error bound, in the behavior's unit [m or rad].")
    dwell: NonNegative = Field(
        default=0.0, description="How long the error must stay below the bound [s]."
    )


class SpeedBelow(_Model):
    """Holds while a behavior's speed (the norm of J v) is below a bound."""

    behavior: Name = Field(description="Name of a behavior of the phase's stack.")
    bound: Positive = Field(description="Speed bound [m/s or rad/s].")
    dwell: NonNegative = Field(
        default=0.0, description="How long the speed must stay below the bound [s]."
    )


class ContactEvent(_Model):
    """Holds while a robot body touches something (made) or touches nothing (lost)."""

    body: Name = Field(description="Name of a robot body.")
    event: Literal["made", "lost"] = Field(description="'made' or 'lost'.")
    dwell: NonNegative = Field(default=0.0, description="How long it must last [s].")


class PushAbsorbed(_Model):
    """Holds once a push has acted during the phase, is over, and the capture point has stayed
    at least `margin` inside the support polygon for `dwell` (a floating base)."""

    margin: FiniteFloat = Field(
        default=0.0,
        description="Least distance of the capture point c + ċ/ω₀ inside the support polygon "
        "[m] (ω₀ = √(g / CoM height)).",
    )
    dwell: NonNegative = Field(
        default=0.2, description="How long the margin must hold after the push [s]."
    )


_CONDITIONS = ("elapsed", "error_below", "speed_below", "contact", "push_absorbed")


class Exit(_Model):
    """One way out of a phase: a condition (exactly one of the condition fields) and where to
    go when it holds."""

    elapsed: Positive | None = Field(default=None, description="Time in the phase [s].")
    error_below: ErrorBelow | None = Field(default=None, description="A behavior's error.")
    speed_below: SpeedBelow | None = Field(default=None, description="A behavior's speed.")
    contact: ContactEvent | None = Field(default=None, description="A contact made or lost.")
    push_absorbed: PushAbsorbed | None = Field(
        default=None, description="A push absorbed (capture-point margin back above a value)."
    )
    then: Name | None = Field(
        default=None,
        description="The phase to go to; 'end' ends the sequence; default the next phase "
        "listed (after the last one, the end).",
    )

    @property
    def kind(self) -> str:
        return next(name for name in _CONDITIONS if getattr(self, name) is not None)

    @property
    def condition(self) -> Any:
        return getattr(self, self.kind)

    @property
    def dwell(self) -> float:
        return 0.0 if self.kind == "elapsed" else self.condition.dwell

    def _problems(self) -> list[Problem]:
        given = [name for name in _CONDITIONS if getattr(self, name) is not None]
        if len(given) == 1:
            return []
        listed = ", ".join(_CONDITIONS)
        if not given:
            return [((), f"an exit needs one condition: one of {listed}")]
        return [((given[1],), f"an exit has one condition, got {', '.join(given)}")]


class Timeout(_Model):
    """The failure branch of a phase: taken when no exit has held after `after` seconds."""

    after: Positive = Field(description="Time in the phase [s].")
    then: Name | None = Field(
        default=None,
        description="The phase to go to (a recovery); none or 'end': the sequence ends there.",
    )


_TARGET_FORMS = [
    {"const": "hold", "type": "string"},
    *(
        {"$ref": f"#/$defs/{name}"}
        for name in (
            "VectorValueTarget",
            "VectorOffsetTarget",
            "VectorSineTarget",
            "VectorWaypointsTarget",
            "JointValueTarget",
            "JointOffsetTarget",
            "JointSineTarget",
            "JointWaypointsTarget",
            "KeyframeTarget",
        )
    ),
]


class BehaviorChange(_Model):
    """A behavior of the stack with some of its fields replaced (a new version of it)."""

    name: Name = Field(description="Name of a behavior of the previous phase's stack.")
    priority: int | None = Field(default=None, ge=0, description="New priority level.")
    weight: FiniteFloat | None = Field(
        default=None, ge=0, le=1e6, description="New weight within its level."
    )
    gains: AnyGains | None = Field(default=None, description="New feedback gains.")
    target: Any = Field(
        default=None,
        description="New target, in the behavior type's target form (started at the phase's "
        "start).",
    )

    def changes(self) -> dict[str, Any]:
        return {key: getattr(self, key) for key in self.model_fields_set if key != "name"}


class Phase(_Model):
    """A named phase: how its stack differs from the previous phase's, and how it ends."""

    name: str = Field(
        pattern=_PHASE_NAME,
        description="Unique name: letters, digits, '_' and '-', not starting with a digit.",
    )
    description: str = Field(default="", description="Free text.")
    remove: list[Name] = Field(default=[], description="Behaviors the phase no longer has.")
    change: list[BehaviorChange] = Field(
        default=[], description="Behaviors whose priority, weight, gains or target change."
    )
    add: list[Behavior] = Field(default=[], description="Behaviors the phase adds.")
    blend: NonNegative = Field(
        default=0.2,
        description="Duration of the smooth hand-over into this phase [s]: behaviors leaving "
        "fade out and entering ones fade in over it; 0 switches at once.",
    )
    until: list[Exit] = Field(
        default=[],
        description="Ways out, the first to hold wins; none: the phase lasts to the end of the "
        "run (or its timeout).",
    )
    timeout: Timeout | None = Field(default=None, description="The failure branch.")


def complete_json_schema(schema: dict) -> None:
    """Give a change's `target` the target forms in the JSON Schema, for editors (validation
    checks it against the behavior's own type once the change is applied)."""
    target = schema["$defs"]["BehaviorChange"]["properties"]["target"]
    target["anyOf"] = [*_TARGET_FORMS, {"type": "null"}]


# --- what each phase holds -----------------------------------------------------------------


@dataclass(frozen=True)
class Version:
    """One version of a behavior: a task of the run.

    Attributes:
        task_name: the task's name (the behavior's, or ``name@phase`` for a later version).
        behavior: its spec.
        loc: where it is written: ``("behaviors", i)``, ``("phases", p, "add", j)`` or
            ``("phases", p, "change", j)``.
    """

    task_name: str
    behavior: BehaviorBase
    loc: YamlPath


@dataclass
class Resolved:
    """The stacks of a sequence.

    Attributes:
        versions: every version, in the order they appear.
        stacks: per phase, behavior name -> its version in the phase.
        problems: what could not be resolved (unknown names, changes that do not validate).
    """

    versions: list[Version]
    stacks: list[dict[str, Version]]
    problems: list[Problem]


def resolve(spec: Any) -> Resolved:
    """Each phase's stack from the file's behaviors and the phases' changes, in list order."""
    current = {
        behavior.name: Version(behavior.name, behavior, ("behaviors", index))
        for index, behavior in enumerate(spec.behaviors)
    }
    versions = list(current.values())
    seen = set(current)
    stacks: list[dict[str, Version]] = []
    problems: list[Problem] = []
    for p, phase in enumerate(getattr(spec, "phases", [])):
        current = dict(current)
        before = list(current)
        for j, name in enumerate(phase.remove):
            if current.pop(name, None) is None:
                message = unknown_name_message("behavior", name, before)
                problems.append((("phases", p, "remove", j), message))
        for j, change in enumerate(phase.change):
            loc = ("phases", p, "change", j)
            base = current.get(change.name)
            if base is None:
                message = unknown_name_message("behavior", change.name, list(current))
                problems.append(((*loc, "name"), message))
                continue
            changed, change_problems = _apply_change(base.behavior, change)
            problems += [((*loc, *where), message) for where, message in change_problems]
            if changed is not None:
                version = Version(_version_name(change.name, phase.name, seen), changed, loc)
                current[change.name] = version
                versions.append(version)
        for j, behavior in enumerate(phase.add):
            loc = ("phases", p, "add", j)
            if behavior.name in current:
                message = (
                    f"behavior {quoted(behavior.name)} is already in the stack; "
                    "change it under 'change', or remove it first"
                )
                problems.append(((*loc, "name"), message))
                continue
            version = Version(_version_name(behavior.name, phase.name, seen), behavior, loc)
            current[behavior.name] = version
            versions.append(version)
        stacks.append(current)
    return Resolved(versions, stacks, problems)


def _version_name(name: str, phase: str, seen: set[str]) -> str:
    if name not in seen:
        seen.add(name)
        return name
    return f"{name}@{phase}"


def _apply_change(base: BehaviorBase, change: BehaviorChange) -> tuple[Any, list[Problem]]:
    """The behavior with the change's fields replaced, validated as its type."""
    changes = change.changes()
    if not changes:
        return None, [((), "a change needs at least one of: priority, weight, gains, target")]
    if "gains" in changes and not behavior_type(base.type).has_gains:
        return None, [(("gains",), f"{base.type} has no gains (it has no feedback)")]
    if "target" in changes and "target" not in type(base).model_fields:
        return None, [(("target",), f"a {base.type} behavior has no target")]
    data = {key: getattr(base, key) for key in base.model_fields_set | {"name", "type"}}
    data.update(changes)
    if "gains" in changes:
        data["gains"] = changes["gains"]
    try:
        return type(base).model_validate(data), []
    except ValidationError as error:
        return None, [_change_problem(details, type(base)) for details in error.errors()]


def _change_problem(details: Any, model: type) -> Problem:
    """A validation error of a changed behavior, located and worded as the schema does."""
    annotation: Any = model
    path: list[str | int] = []
    for element in details["loc"]:
        annotation, is_tag = messages.step(annotation, element)
        if not is_tag:
            path.append(element)
    try:
        extra, message, _ = messages.word_error(details, tuple(path), annotation, model)
    except Exception:
        extra, message = (), details["msg"]
    return (*path, *extra), message


# --- checks that need no robot -------------------------------------------------------------


def transitions(spec: Any) -> list[list[tuple[int | None, str]]]:
    """Per phase, where each way out leads: (phase index or None for the end, the way)."""
    names = {phase.name: index for index, phase in enumerate(spec.phases)}
    graph = []
    for index, phase in enumerate(spec.phases):
        following = index + 1 if index + 1 < len(spec.phases) else None
        edges = []
        for exit_ in phase.until:
            target = following if exit_.then is None else names.get(exit_.then)
            edges.append((target, exit_.kind))
        if phase.timeout is not None:
            target = None if phase.timeout.then in (None, END) else names.get(phase.timeout.then)
            edges.append((target, "timeout"))
        graph.append(edges)
    return graph


def sequence_problems(spec: Any) -> list[Problem]:
    """Unknown behaviors and phases, conditions on behaviors a phase does not have, exits
    that go nowhere, phases no path reaches and cycles that can go round without time
    passing."""
    phases = spec.phases
    if not phases:
        return []
    problems: list[Problem] = []
    names = [phase.name for phase in phases]
    first: dict[str, int] = {}
    for index, name in enumerate(names):
        if name == END:
            problems.append(
                (("phases", index, "name"), f"{quoted(END)} is reserved: it ends the sequence")
            )
        if name in first:
            message = f"duplicate phase name {quoted(name)} (first at index {first[name]})"
            problems.append((("phases", index, "name"), message))
        first.setdefault(name, index)
    for index, behavior in enumerate(spec.behaviors):
        problems += _schedule_problems(behavior, ("behaviors", index))
    resolved = resolve(spec)
    problems += resolved.problems
    for p, (phase, stack) in enumerate(zip(phases, resolved.stacks, strict=True)):
        for j, behavior in enumerate(phase.add):
            problems += _schedule_problems(behavior, ("phases", p, "add", j))
        removed = set(phase.remove)
        for k, exit_ in enumerate(phase.until):
            loc = ("phases", p, "until", k)
            problems += _exit_problems(exit_, loc, stack, removed, phase.name)
            if exit_.then is not None and exit_.then != END and exit_.then not in first:
                problems.append(((*loc, "then"), unknown_name_message("phase", exit_.then, names)))
        timeout = phase.timeout
        if timeout is not None and timeout.then not in (None, END) and timeout.then not in first:
            message = unknown_name_message("phase", timeout.then, names)
            problems.append((("phases", p, "timeout", "then"), message))
    if problems:
        return problems
    graph = transitions(spec)
    reached = {0}
    frontier = [0]
    while frontier:
        for target, _ in graph[frontier.pop()]:
            if target is not None and target not in reached:
                reached.add(target)
                frontier.append(target)
    for index in range(len(phases)):
        if index not in reached:
            problems.append(
                (
                    ("phases", index, "name"),
                    f"phase {quoted(names[index])} is unreachable: no exit of the phases before "
                    "it leads to it (the first phase starts the sequence)",
                )
            )
    problems += _timeless_cycles(spec, graph)
    return problems


def _schedule_problems(behavior: BehaviorBase, loc: YamlPath) -> list[Problem]:
    return [
        (
            (*loc, key),
            f"'{key}' does not apply in a file with phases: the phases decide when each "
            "behavior acts",
        )
        for key in ("start", "stop", "blend")
        if key in behavior.model_fields_set
    ]


def _exit_problems(
    exit_: Exit, loc: YamlPath, stack: dict[str, Version], removed: set[str], phase: str
) -> list[Problem]:
    if exit_.kind not in ("error_below", "speed_below"):
        return []
    name = exit_.condition.behavior
    where = (*loc, exit_.kind, "behavior")
    if name in removed and name not in stack:
        return [
            (
                where,
                f"behavior {quoted(name)} is removed in phase {quoted(phase)}: "
                "this condition can never hold",
            )
        ]
    if name not in stack:
        return [(where, unknown_name_message("behavior", name, list(stack)))]
    version = stack[name]
    kind = version.behavior.type
    if exit_.kind == "error_below" and not behavior_type(kind).has_error:
        return [(where, f"{kind} has no error to bound (its potential is the torque itself)")]
    return []


def _waits(exit_: Exit) -> bool:
    """Whether an exit needs time to pass in its phase before it can hold."""
    return exit_.kind == "elapsed" or exit_.dwell > 0.0


def _timeless_cycles(spec: Any, graph: list[list[tuple[int | None, str]]]) -> list[Problem]:
    """Cycles of phases every one of which may end on its first tick (an exit along the cycle
    that does not wait): the sequence could then switch phases on every tick, forever."""
    phases = spec.phases
    instant: list[list[int]] = []
    for index, phase in enumerate(phases):
        targets = []
        for exit_, (target, _) in zip(phase.until, graph[index], strict=False):
            if target is not None and not _waits(exit_):
                targets.append(target)
        instant.append(targets)
    problems: list[Problem] = []
    reported: set[frozenset[int]] = set()
    for start in range(len(phases)):
        # Depth-first search for a path of instant exits back to `start`.
        stack = [(start, [start])]
        while stack:
            node, path = stack.pop()
            for target in instant[node]:
                if target == start:
                    members = frozenset(path)
                    if members not in reported:
                        reported.add(members)
                        cycle = " → ".join(phases[i].name for i in [*path, start])
                        problems.append(
                            (
                                ("phases", min(path), "until"),
                                f"phases {cycle} form a cycle that can go round without time "
                                "passing (no exit along it waits): give one of them an "
                                "'elapsed' exit or a 'dwell'",
                            )
                        )
                elif target not in path:
                    stack.append((target, [*path, target]))
    return problems


__all__ = [
    "END",
    "BehaviorChange",
    "ContactEvent",
    "ErrorBelow",
    "Exit",
    "Phase",
    "PushAbsorbed",
    "Resolved",
    "SpeedBelow",
    "Timeout",
    "Version",
    "complete_json_schema",
    "resolve",
    "sequence_problems",
    "transitions",
]
