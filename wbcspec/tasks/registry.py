"""The registry of behavior types, filled by the type modules' own declarations.

Each module of `wbcspec.tasks` that defines a behavior type ends with one `register(BehaviorType(
...))`: the type's name (its `type:` in a file), its spec model, its task class, its builder and
what the rest of the package needs to know about it. Importing `wbcspec.tasks` imports every
type module, so the registry is full whenever the package is; a module registered later (a
plugin) is seen by the schema at once (`on_change`).

The schema's union of behaviors, the compiler's builders, the recorder's target markers and the
tests' lists of types all come from here.
"""

from __future__ import annotations

import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from wbcspec.robot import ObstacleGeometry, Robot
    from wbcspec.tasks.base import Task
    from wbcspec.tasks.building import BuildContext
    from wbcspec.tasks.spec import BehaviorBase

Builder = Callable[[Any, "BuildContext"], "Task | None"]
# A type's own check of a behavior at the start state (`wbc check`): the robot, its MuJoCo data
# after forward kinematics at the initial state and the behavior's spec, to the warnings, each at
# a path inside the behavior (("at",): its `at` field) with its message.
StartCheck = Callable[["Robot", Any, Any], "list[tuple[tuple[str | int, ...], str]]"]
"""Builds a behavior's task from its validated spec, or reports its problems to the context
(unknown frames, joints, ...) and returns None."""

FINITE_DIFFERENCE_CHECKS = ("error_jacobian", "drift", "inverse_dynamics")
"""What `tests/test_tasks.py` checks against finite differences:

* ``error_jacobian``: J = ∂x/∂q along every velocity direction, x read as −e at a fixed
  reference (the rows of a barrier that does not push, e = 0, left out);
* ``drift``: J̇ v = d/dt (J v) along q(t) = q ⊕ v t;
* ``inverse_dynamics``: J = ∂Γ/∂v̇ of the joint torque Γ(q, v, v̇) (an effort-like task).
"""


@dataclass(frozen=True)
class FiniteDifferenceCase:
    """The tasks of a type checked against finite differences on the humanoid.

    Attributes:
        variants: name -> a builder of the task on a robot (the fixed or the floating humanoid,
            with ``obstacles`` added); the names are the tests' ids, unique over all types.
        checks: which of `FINITE_DIFFERENCE_CHECKS` apply.
        obstacles: scene obstacles the tasks need.
        near_keyframe: states near the ``stand`` keyframe (else over the whole joint ranges).
        tolerance: factor on the suite's tolerances (a distance MuJoCo measures to 1e-12 m
            differentiates to no better than about 1e-6).
    """

    variants: dict[str, Callable[[Robot], Task]]
    checks: tuple[str, ...] = ("error_jacobian", "drift")
    obstacles: tuple[ObstacleGeometry, ...] = ()
    near_keyframe: bool = False
    tolerance: float = 1.0


@dataclass(frozen=True)
class TypeDoc:
    """A type's row in the README's table of behavior types (`tests/test_readme.py` checks it)."""

    coordinates: str
    potential: str
    target: str

    def row(self, name: str) -> str:
        return f"| `{name}` | {self.coordinates} | {self.potential} | {self.target} |"


@dataclass(frozen=True)
class BehaviorType:
    """One behavior type: everything the package knows of it, declared in its module.

    Attributes:
        name: the ``type:`` of a behavior file, the spec model's ``type`` literal and the task
            class's ``type_name``.
        spec: the pydantic model of the behavior (a `BehaviorBase` subclass).
        task: the task class.
        build: the builder (`Builder`).
        finite_difference_case: what the finite-difference suite checks of it.
        doc: its row of the README's table.
        has_gains: whether it has feedback gains (effort has none: its gains are not checked
            against the control rate, and a phase cannot change them).
        has_error: whether its error is one a phase can wait on (`error_below`).
        draws_target: whether the recorder draws its target as a point marker (a 3-vector in
            world, or a pose's position).
        is_barrier: whether it is a barrier acting only inside a zone (its rows outside are
            inactive, not shadowed; plots say "outside its zone").
        reaches_point: whether its target is a point its frame reaches (`frame`, `point`,
            maybe `axes`): `wbc check` warns of target points beyond its chain's reach.
        start_check: its own warnings at the start state (`StartCheck`), None for none.
        targets_com: whether its target is the robot's centre of mass: on a floating base
            `wbc check` warns of a target beyond the supports' polygon (no stance holds it).
    """

    name: str
    spec: type[BehaviorBase]
    task: type[Task]
    build: Builder
    finite_difference_case: FiniteDifferenceCase
    doc: TypeDoc
    has_gains: bool = True
    has_error: bool = True
    draws_target: bool = False
    is_barrier: bool = False
    reaches_point: bool = False
    start_check: StartCheck | None = None
    targets_com: bool = False


_TYPES: dict[str, BehaviorType] = {}
_LISTENERS: list[Callable[[], None]] = []


def register(kind: BehaviorType) -> BehaviorType:
    """Adds a type to the registry (its module's own declaration), in registration order.

    Raises:
        ValueError: a type of that name is registered already, or the spec's ``type`` literal or
            the task's ``type_name`` is not the type's name.
    """
    literal = typing.get_args(kind.spec.model_fields["type"].annotation)
    if literal != (kind.name,):
        raise ValueError(
            f"behavior type {kind.name!r}: its spec {kind.spec.__name__} has type {literal!r}"
        )
    if kind.task.type_name != kind.name:
        raise ValueError(
            f"behavior type {kind.name!r}: its task {kind.task.__name__} has type_name "
            f"{kind.task.type_name!r}"
        )
    if kind.name in _TYPES:
        raise ValueError(
            f"behavior type {kind.name!r} is registered already (by {_TYPES[kind.name].build.__module__})"
        )
    _TYPES[kind.name] = kind
    _changed()
    return kind


def unregister(name: str) -> BehaviorType:
    """Removes a type (a plugin's, or a test's throw-away one) and returns it."""
    kind = _TYPES.pop(name)
    _changed()
    return kind


def on_change(listener: Callable[[], None]) -> None:
    """Calls ``listener`` after every registration or removal (the schema rebuilds its union)."""
    _LISTENERS.append(listener)


def _changed() -> None:
    for listener in _LISTENERS:
        listener()


def behavior_types() -> dict[str, BehaviorType]:
    """Every registered type by name, in registration order (a copy)."""
    return dict(_TYPES)


def type_names() -> tuple[str, ...]:
    """The registered types' names, in registration order."""
    return tuple(_TYPES)


def behavior_type(name: str) -> BehaviorType:
    """The registered type of that name (KeyError if none)."""
    return _TYPES[name]


def draws_target(type_name: str) -> bool:
    """Whether a task of this type name has its target drawn as a point marker."""
    kind = _TYPES.get(type_name)
    return kind is not None and kind.draws_target


def barrier_types() -> frozenset[str]:
    """The names of the barrier types."""
    return frozenset(name for name, kind in _TYPES.items() if kind.is_barrier)


TYPE_TABLE_HEADER = (
    "| type | coordinates x | potential U | target |",
    "|---|---|---|---|",
)


def type_table() -> str:
    """The README's table of behavior types, one row per registered type (`TypeDoc`)."""
    rows = [kind.doc.row(name) for name, kind in _TYPES.items()]
    return "\n".join((*TYPE_TABLE_HEADER, *rows))
