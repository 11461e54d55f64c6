"""The schema of behavior files, as pydantic models, and its user-facing validation.

A behavior file lists prioritized behaviors (tasks) of a whole-body controller: where a frame
should go, how the posture should look, what to avoid. This module defines what such a file may
contain (the models double as the JSON Schema used by editors, see ``schema/behavior.schema.json``)
and turns pydantic's validation errors into one ``file:line:col: field: message`` line per
problem.

Regenerate the JSON Schema after changing the models with::

    python -m wbcspec.behavior_file.schema > schema/behavior.schema.json
"""

from __future__ import annotations

import functools
import json
import math
import operator
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import UnionType
from typing import (
    TYPE_CHECKING,
    Annotated,
    Any,
    ClassVar,
    Literal,
    Union,
    get_args,
    get_origin,
)

from annotated_types import MaxLen, MinLen
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    FiniteFloat,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic.fields import FieldInfo
from pydantic_core import ErrorDetails, InitErrorDetails, PydanticCustomError

from wbcspec.behavior_file.yaml_source import YamlDocument, YamlPath, load_yaml_source
from wbcspec.controller_names import ControllerName
from wbcspec.errors import (
    Diagnostic,
    SpecError,
    format_name_list,
    in_file_order,
    nearest_names,
    quoted,
    unknown_name_message,
)

__all__ = [
    "AXES_CHOICES",
    "BEHAVIOR_TYPES",
    "JSON_SCHEMA_DIALECT",
    "JSON_SCHEMA_TITLE",
    "MAX_DURATION",
    "AnyGains",
    "Behavior",
    "BehaviorBase",
    "BehaviorFile",
    "ComBehavior",
    "DistanceBehavior",
    "EffortBehavior",
    "FrequencyGains",
    "Gains",
    "Initial",
    "JointLimitsBehavior",
    "JointOffsetTarget",
    "JointSine",
    "JointSineTarget",
    "JointValueTarget",
    "JointWaypoint",
    "JointWaypointsTarget",
    "KeyframeTarget",
    "LookAtBehavior",
    "Obstacle",
    "ObstacleBehavior",
    "OrientationBehavior",
    "PoseBehavior",
    "PositionBehavior",
    "PostureBehavior",
    "PostureTarget",
    "Push",
    "StiffnessDampingGains",
    "VectorOffsetTarget",
    "VectorSine",
    "VectorSineTarget",
    "VectorTarget",
    "VectorValueTarget",
    "VectorWaypoint",
    "VectorWaypointsTarget",
    "behavior_json_schema",
    "load_behavior_spec",
]

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
JSON_SCHEMA_TITLE = "wbcspec behavior file"

AXES_CHOICES = ("x", "y", "z", "xy", "xz", "yz", "xyz")
# The longest simulation a file (or `--duration`) may ask for [s]: an hour at 1 kHz.
MAX_DURATION = 3600
_NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_\-]*$"

# Error types of the problems raised by our own validators; the converter recognises them.
_PROBLEM_ERROR = "wbc_problem"
_FORM_ERROR = "wbc_form"
_BEHAVIOR_TYPE_ERROR = "wbc_behavior_type"

# Tags of the hand-discriminated unions. They show up in pydantic's error locations; the prefix
# tells them apart from field names so they can be dropped from the paths shown to users.
_TAG_PREFIX = "form:"

Problem = tuple[YamlPath, str]
"""A problem found by a model's own checks: location relative to the model, and message."""


# --------------------------------------------------------------------------------------------
# Reusable field types
# --------------------------------------------------------------------------------------------


def _problem_error(message: str) -> PydanticCustomError:
    # The message goes through the context, not the template, so braces in user-provided names
    # are not taken for placeholders.
    return PydanticCustomError(_PROBLEM_ERROR, "{message}", {"message": message})


def _raise_problems(title: str, problems: Sequence[Problem]) -> None:
    """Raises all problems at once, each at its own location.

    Raising a ValidationError from a validator is how pydantic lets one check report several
    errors with locations deeper than the validated object.
    """
    if problems:
        raise ValidationError.from_exception_data(
            title,
            [
                InitErrorDetails(type=_problem_error(message), loc=loc, input=None)
                for loc, message in problems
            ],
        )


def _normalised(values: Sequence[float]) -> list[float] | None:
    norm = math.sqrt(sum(value * value for value in values))
    if norm < 1e-9 or not math.isfinite(norm):
        return None
    return [value / norm for value in values]


def _normalise_quaternion(quaternion: list[float]) -> list[float]:
    normalised = _normalised(quaternion)
    if normalised is None:
        raise _problem_error("a quaternion [w, x, y, z] must not be zero")
    return normalised


@dataclass(frozen=True)
class _FormHint:
    """What a hand-discriminated union accepts, to word the error when nothing fits."""

    expected: str
    fields: tuple[str, ...]
    exclusive: tuple[tuple[str, ...], ...]


_FORM_HINTS: dict[str, _FormHint] = {}


# The tagged unions below are built at run time by `_tagged_union` (pydantic reads them as
# types); a static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


def _tagged_union(
    forms: dict[str, Any],
    choose: Callable[[Any], str | None],
    *,
    expected: str,
    fields: Sequence[str] = (),
    exclusive: Sequence[Sequence[str]] = (),
) -> Any:
    """Builds a union whose branch is picked by ``choose`` instead of tried one after the other.

    Trying each branch (pydantic's default) reports the errors of every branch for a single
    mistake; picking the branch from the input's shape gives one precise error instead.

    Args:
        forms: Branch tag (without prefix) to branch type.
        choose: Maps an input to the tag of its branch (without prefix), or None if none fits.
        expected: Words for what is accepted, for the error when no branch fits.
        fields: Mapping keys that pick a branch, for "did you mean" hints.
        exclusive: Groups of keys that must not be mixed (a hint on why nothing fits).

    Returns:
        An annotated union type.
    """
    members = [Annotated[member, Tag(_TAG_PREFIX + tag)] for tag, member in forms.items()]

    def discriminate(value: Any) -> str | None:
        tag = choose(value)
        return None if tag is None else _TAG_PREFIX + tag

    message = f"expected {expected}"
    # Kept aside rather than in the error context: a dict in the Discriminator would make the
    # type unhashable, and `Type | None` hashes its members.
    _FORM_HINTS[message] = _FormHint(
        expected=expected,
        fields=tuple(fields),
        exclusive=tuple(tuple(group) for group in exclusive),
    )
    return Annotated[
        functools.reduce(operator.or_, members),
        Discriminator(discriminate, custom_error_type=_FORM_ERROR, custom_error_message=message),
    ]


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _number_or_list(value: Any) -> str | None:
    if _is_number(value):
        return "number"
    return "list" if isinstance(value, list) else None


Name = Annotated[str, Field(min_length=1)]
NonNegative = Annotated[FiniteFloat, Field(ge=0)]
Positive = Annotated[FiniteFloat, Field(gt=0)]
# Physically sane magnitudes. A number far beyond them (1e308) would make a gain, a target or a
# force non-finite in the controller or the simulator, so the file is refused at that number.
MAX_MAGNITUDE = 1e3
"""[m or rad] positions, targets, offsets and angles (a kilometre, 160 turns)."""
MAX_BODY_OFFSET = 10.0
"""[m] a point given in a robot frame (humanoid bodies are well under a metre)."""
MAX_PUSH_FORCE = 1e4
"""[N] per component of a push: about ten times a heavy humanoid's weight."""
MAX_FREQUENCY = 200.0
"""[Hz] of a sine target, like the gains' natural frequency."""
Bounded = Annotated[FiniteFloat, Field(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]
Vec3 = Annotated[list[Bounded], Field(min_length=3, max_length=3)]
BodyOffset = Annotated[
    list[Annotated[FiniteFloat, Field(ge=-MAX_BODY_OFFSET, le=MAX_BODY_OFFSET)]],
    Field(min_length=3, max_length=3),
]
Force = Annotated[
    list[Annotated[FiniteFloat, Field(ge=-MAX_PUSH_FORCE, le=MAX_PUSH_FORCE)]],
    Field(min_length=3, max_length=3),
]
Vector = Annotated[list[Bounded], Field(min_length=1)]
Quaternion = Annotated[
    list[FiniteFloat],
    Field(min_length=4, max_length=4),
    AfterValidator(_normalise_quaternion),
]
Rgba = Annotated[list[Annotated[FiniteFloat, Field(ge=0, le=1)]], Field(min_length=4, max_length=4)]
Axes = Literal["x", "y", "z", "xy", "xz", "yz", "xyz"]

SineFrequency = Annotated[FiniteFloat, Field(gt=0, le=MAX_FREQUENCY)]
JointValues = _tagged_union(
    {"list": Vector, "mapping": dict[str, Bounded]},
    lambda value: (
        "list" if isinstance(value, list) else "mapping" if isinstance(value, dict) else None
    ),
    expected="a list of numbers (one per joint) or a mapping of joint name to number",
)
Frequencies = _tagged_union(
    {"number": SineFrequency, "list": Annotated[list[SineFrequency], Field(min_length=1)]},
    _number_or_list,
    expected="a positive number or a list of positive numbers [Hz]",
)
Phases = _tagged_union(
    {"number": FiniteFloat, "list": Annotated[list[FiniteFloat], Field(min_length=1)]},
    _number_or_list,
    expected="a number or a list of numbers [rad]",
)
JointSelection = _tagged_union(
    {"all": Literal["all"], "list": Annotated[list[Name], Field(min_length=1)]},
    lambda value: "all" if value == "all" else "list" if isinstance(value, list) else None,
    expected="'all' or a list of joint names",
)


class _Model(BaseModel):
    """Common configuration of all models: unknown fields, type coercion and NaN are refused."""

    # strict: a YAML string "1.0" is not silently taken for a number, nor 1 for a name.
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

    def _problems(self) -> list[Problem]:
        """Checks that involve several fields; overridden by models that need them."""
        return []

    @model_validator(mode="after")
    def _check_consistency(self) -> _Model:
        _raise_problems(type(self).__name__, self._problems())
        return self


def _duplicates(names: Sequence[str], loc: YamlPath, kind: str) -> list[Problem]:
    """Reports each repeated name at its repetition (``loc`` is the list's location)."""
    first_index: dict[str, int] = {}
    problems: list[Problem] = []
    for index, name in enumerate(names):
        if name in first_index:
            message = f"duplicate {kind} {quoted(name)} (first at index {first_index[name]})"
            problems.append(((*loc, index), message))
        else:
            first_index[name] = index
    return problems


# --------------------------------------------------------------------------------------------
# File-level settings
# --------------------------------------------------------------------------------------------


class Initial(_Model):
    """Initial state of the robot at the start of the simulation."""

    keyframe: Name | None = Field(
        default=None,
        description="Name of a keyframe of the robot model to start from (applied before "
        "'joints').",
    )
    joints: dict[str, Bounded] = Field(
        default_factory=dict,
        description="Initial joint values: MuJoCo joint name -> value [rad] (or [m] for slide "
        "joints). Overrides the keyframe.",
    )
    base_position: Vec3 | None = Field(
        default=None, description="Initial position of a floating base [x, y, z] in world [m]."
    )
    base_orientation: Quaternion | None = Field(
        default=None,
        description="Initial orientation of a floating base as a quaternion [w, x, y, z] "
        "(normalised on load).",
    )


_SIZE_LAYOUTS = {
    "sphere": "[radius]",
    "box": "[hx, hy, hz] (half sizes)",
    "capsule": "[radius, half_length]",
}


class Obstacle(_Model):
    """A static obstacle added to the scene, to be avoided by 'obstacle' behaviors."""

    name: Name = Field(description="Unique name, referred to by 'obstacle' behaviors.")
    shape: Literal["sphere", "box", "capsule"] = Field(description="Geometric shape.")
    position: Vec3 = Field(description="Center [x, y, z] in world [m].")
    size: list[Annotated[FiniteFloat, Field(gt=0, le=100)]] = Field(
        min_length=1,
        max_length=3,
        description="Sizes [m]: sphere [radius]; box [hx, hy, hz] half sizes; capsule "
        "[radius, half_length].",
    )
    orientation: Quaternion = Field(
        default=[1.0, 0.0, 0.0, 0.0],
        description="Orientation as a quaternion [w, x, y, z] (normalised on load).",
    )
    rgba: Rgba = Field(
        default=[0.9, 0.3, 0.2, 0.6],
        description="Display color [red, green, blue, alpha], each in [0, 1].",
    )

    def _problems(self) -> list[Problem]:
        expected_length = len(_SIZE_LAYOUTS[self.shape].split(","))
        if len(self.size) != expected_length:
            return [
                (
                    ("size",),
                    f"a {self.shape} needs {expected_length} size value"
                    f"{'s' if expected_length > 1 else ''} {_SIZE_LAYOUTS[self.shape]}, "
                    f"got {len(self.size)}",
                )
            ]
        return []


class Contact(_Model):
    """A support of a floating base: a frame on a sole in flat contact, or a point contact."""

    frame: Name = Field(description="Name of the robot site (or body) at the contact.")
    type: Literal["flat", "point"] = Field(
        default="flat",
        description="flat: the frame lies on a flat sole (a box, mesh or plane face), which "
        "carries a force and a moment; point: a force at the frame's origin only (a sphere or "
        "capsule foot).",
    )
    friction: Positive | None = Field(
        default=None,
        le=10.0,
        description="Coulomb friction coefficient against the floor (rubber on concrete is about "
        "1); none: the model's.",
    )


class Push(_Model):
    """An external force applied to a robot body for a while (a disturbance)."""

    body: Name = Field(description="Name of the robot body that is pushed.")
    force: Force = Field(description="Force [fx, fy, fz] in world axes [N].")
    start: NonNegative = Field(description="Time at which the push starts [s].")
    duration: Positive = Field(description="How long the push lasts [s].")
    point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0],
        description="Point of application as an offset in the body frame [m].",
    )


# --------------------------------------------------------------------------------------------
# Gains
# --------------------------------------------------------------------------------------------


class Gains(_Model):
    """Base of the two ways to write feedback gains (unit-mass level, i.e. accelerations)."""

    form: ClassVar[str]

    def stiffness_damping(self) -> tuple[float, float]:
        """Returns the gains as (stiffness kp [1/s^2], damping kd [1/s])."""
        raise NotImplementedError


class StiffnessDampingGains(Gains):
    """Gains given directly as stiffness and damping."""

    form: ClassVar[str] = "stiffness"
    stiffness: FiniteFloat = Field(ge=0, le=1e6, description="Stiffness kp [1/s^2].")
    damping: FiniteFloat = Field(ge=0, le=1e4, description="Damping kd [1/s].")

    def stiffness_damping(self) -> tuple[float, float]:
        """Returns the gains as (stiffness kp [1/s^2], damping kd [1/s])."""
        return self.stiffness, self.damping


class FrequencyGains(Gains):
    """Gains given as the natural frequency and damping ratio of the tracking error."""

    form: ClassVar[str] = "frequency"
    frequency: FiniteFloat = Field(gt=0, le=200, description="Natural frequency f [Hz].")
    damping_ratio: FiniteFloat = Field(
        default=1.0, ge=0, le=100, description="Damping ratio zeta (1 is critical damping)."
    )

    def stiffness_damping(self) -> tuple[float, float]:
        """Returns the gains as (kp, kd) = ((2 pi f)^2, 2 zeta (2 pi f))."""
        angular_frequency = 2.0 * math.pi * self.frequency
        return angular_frequency**2, 2.0 * self.damping_ratio * angular_frequency


_STIFFNESS_KEYS = ("stiffness", "damping")
_FREQUENCY_KEYS = ("frequency", "damping_ratio")


def _gains_form(value: Any) -> str | None:
    if isinstance(value, Gains):
        return value.form
    if not isinstance(value, dict):
        return None
    uses_stiffness = any(key in value for key in _STIFFNESS_KEYS)
    uses_frequency = any(key in value for key in _FREQUENCY_KEYS)
    if uses_stiffness == uses_frequency:
        return None  # both forms mixed, or neither
    return "stiffness" if uses_stiffness else "frequency"


AnyGains = _tagged_union(
    {"stiffness": StiffnessDampingGains, "frequency": FrequencyGains},
    _gains_form,
    expected="gains as either {stiffness, damping} or {frequency, damping_ratio}",
    fields=(*_STIFFNESS_KEYS, *_FREQUENCY_KEYS),
    exclusive=(_STIFFNESS_KEYS, _FREQUENCY_KEYS),
)
_DEFAULT_GAINS = FrequencyGains(frequency=2.0, damping_ratio=1.0)
# A barrier must stop a joint or body inside its zone: at unit mass and critical damping the
# overshoot past the zone's edge is about v / ω, so a 0.15 rad margin stops 2 rad/s at 10 Hz.
_BARRIER_GAINS = FrequencyGains(frequency=10.0, damping_ratio=1.0)


# --------------------------------------------------------------------------------------------
# Targets
# --------------------------------------------------------------------------------------------


class _Target(_Model):
    form: ClassVar[str]


class VectorValueTarget(_Target):
    """Track a fixed value."""

    form: ClassVar[str] = "value"
    value: Vector = Field(description="The value to reach.")


class VectorOffsetTarget(_Target):
    """Track the value at the behavior's start plus a fixed offset."""

    form: ClassVar[str] = "offset"
    offset: Vector = Field(description="Offset added to the value at the behavior's start.")


class _SineBase(_Model):
    frequency: Frequencies = Field(
        description="Frequency [Hz]: one for all components, or one per component."
    )
    phase: Phases = Field(
        default=0.0, description="Phase [rad]: one for all components, or one per component."
    )

    def _problems(self) -> list[Problem]:
        problems: list[Problem] = []
        # Every subclass declares an `amplitude` list or mapping.
        size = len(self.amplitude)  # type: ignore[attr-defined]
        for name in ("frequency", "phase"):
            values = getattr(self, name)
            if isinstance(values, list) and len(values) != size:
                message = f"expected one {name} per amplitude value ({size}), got {len(values)}"
                problems.append(((name,), message))
        return problems


class VectorSine(_SineBase):
    """A sinusoid: amplitude * sin(2 pi frequency t + phase)."""

    amplitude: Vector = Field(description="Amplitude of each component.")


class VectorSineTarget(_Target):
    """Oscillate around the value at the start (plus an offset); starts at the start value."""

    form: ClassVar[str] = "sine"
    sine: VectorSine = Field(description="The oscillation.")
    offset: Vector | None = Field(
        default=None, description="Center offset from the value at the start (default zeros)."
    )


class VectorWaypoint(_Model):
    """A value to pass through at a given time."""

    time: NonNegative = Field(description="Time since the behavior's start [s].")
    value: Vector = Field(description="The value at that time.")


def _time_order_problems(times: Sequence[float]) -> list[Problem]:
    return [
        (
            ("waypoints", index, "time"),
            f"waypoint times must strictly increase, but {times[index]:g} s is not after "
            f"{times[index - 1]:g} s",
        )
        for index in range(1, len(times))
        if times[index] <= times[index - 1]
    ]


class VectorWaypointsTarget(_Target):
    """Move through waypoints with minimum-jerk interpolation."""

    form: ClassVar[str] = "waypoints"
    waypoints: list[VectorWaypoint] = Field(
        min_length=1, description="Waypoints, in strictly increasing time."
    )
    relative: bool = Field(
        default=False, description="If true, waypoint values are offsets from the start value."
    )

    def _problems(self) -> list[Problem]:
        return _time_order_problems([waypoint.time for waypoint in self.waypoints])


class JointValueTarget(_Target):
    """Track a fixed joint configuration."""

    form: ClassVar[str] = "value"
    value: JointValues = Field(
        description="Joint values [rad]: a list (one per joint) or joint name -> value; joints "
        "a mapping leaves out hold their start value."
    )


class JointOffsetTarget(_Target):
    """Track the configuration at the behavior's start plus a fixed offset."""

    form: ClassVar[str] = "offset"
    offset: JointValues = Field(
        description="Joint offsets [rad]: a list (one per joint) or joint name -> offset."
    )


class JointSine(_SineBase):
    """A sinusoid on joint values: amplitude * sin(2 pi frequency t + phase)."""

    amplitude: JointValues = Field(
        description="Amplitude [rad]: a list (one per joint) or joint name -> amplitude."
    )


class JointSineTarget(_Target):
    """Oscillate joints around the start configuration (plus an offset)."""

    form: ClassVar[str] = "sine"
    sine: JointSine = Field(description="The oscillation.")
    offset: JointValues | None = Field(
        default=None, description="Center offset from the start configuration (default zeros)."
    )


class JointWaypoint(_Model):
    """A joint configuration to pass through at a given time."""

    time: NonNegative = Field(description="Time since the behavior's start [s].")
    value: JointValues = Field(
        description="Joint values [rad]: a list (one per joint) or joint name -> value; joints "
        "a mapping leaves out stay where the previous waypoint put them (at their start value "
        "before the first)."
    )


class JointWaypointsTarget(_Target):
    """Move the joints through waypoints with minimum-jerk interpolation."""

    form: ClassVar[str] = "waypoints"
    waypoints: list[JointWaypoint] = Field(
        min_length=1, description="Waypoints, in strictly increasing time."
    )
    relative: bool = Field(
        default=False, description="If true, waypoint values are offsets from the start value."
    )

    def _problems(self) -> list[Problem]:
        return _time_order_problems([waypoint.time for waypoint in self.waypoints])


class KeyframeTarget(_Target):
    """Track the joint configuration of a keyframe of the robot model."""

    form: ClassVar[str] = "keyframe"
    keyframe: Name = Field(description="Name of the keyframe.")


def _target_chooser(forms: Sequence[str]) -> Callable[[Any], str | None]:
    # Keys are tested in this order because a sine target may also carry an 'offset'.
    order = ("sine", "waypoints", "keyframe", "value", "offset")
    precedence = [form for form in order if form in forms]

    def choose(value: Any) -> str | None:
        if isinstance(value, str):
            return "hold" if value == "hold" else None
        if isinstance(value, _Target):
            return value.form
        if isinstance(value, dict):
            return next((form for form in precedence if form in value), None)
        return None

    return choose


_VECTOR_FORMS = ("value", "offset", "sine", "waypoints")
VectorTarget = _tagged_union(
    {
        "hold": Literal["hold"],
        "value": VectorValueTarget,
        "offset": VectorOffsetTarget,
        "sine": VectorSineTarget,
        "waypoints": VectorWaypointsTarget,
    },
    _target_chooser(_VECTOR_FORMS),
    expected="'hold' or a mapping with one of: " + ", ".join(_VECTOR_FORMS),
    fields=_VECTOR_FORMS,
)
_POSTURE_FORMS = (*_VECTOR_FORMS, "keyframe")
PostureTarget = _tagged_union(
    {
        "hold": Literal["hold"],
        "value": JointValueTarget,
        "offset": JointOffsetTarget,
        "sine": JointSineTarget,
        "waypoints": JointWaypointsTarget,
        "keyframe": KeyframeTarget,
    },
    _target_chooser(_POSTURE_FORMS),
    expected="'hold' or a mapping with one of: " + ", ".join(_POSTURE_FORMS),
    fields=_POSTURE_FORMS,
)


def _size_problem(loc: YamlPath, values: Sequence[float], size: int, meaning: str) -> list[Problem]:
    if len(values) == size:
        return []
    return [(loc, f"expected {size} value{'s' if size > 1 else ''} ({meaning}), got {len(values)}")]


def _vector_target_problems(
    target: Any,
    *,
    value_size: int,
    value_meaning: str,
    motion_size: int,
    motion_meaning: str,
) -> list[Problem]:
    """Checks the sizes of a vector target's values.

    Args:
        target: The validated target.
        value_size: Size of an absolute value (e.g. 4 for a quaternion).
        value_meaning: Words for an absolute value's layout.
        motion_size: Size of offsets, amplitudes and waypoints (e.g. 3 for a rotation vector).
        motion_meaning: Words for their layout.

    Returns:
        Problems located relative to the behavior.
    """
    if isinstance(target, VectorValueTarget):
        return _size_problem(("target", "value"), target.value, value_size, value_meaning)
    if isinstance(target, VectorOffsetTarget):
        return _size_problem(("target", "offset"), target.offset, motion_size, motion_meaning)
    problems: list[Problem] = []
    if isinstance(target, VectorSineTarget):
        amplitude_loc = ("target", "sine", "amplitude")
        problems += _size_problem(amplitude_loc, target.sine.amplitude, motion_size, motion_meaning)
        if target.offset is not None:
            offset_loc = ("target", "offset")
            problems += _size_problem(offset_loc, target.offset, motion_size, motion_meaning)
    elif isinstance(target, VectorWaypointsTarget):
        for index, waypoint in enumerate(target.waypoints):
            loc = ("target", "waypoints", index, "value")
            problems += _size_problem(loc, waypoint.value, motion_size, motion_meaning)
    return problems


# --------------------------------------------------------------------------------------------
# Behaviors
# --------------------------------------------------------------------------------------------


def _max_speed(unit: str, default: float, applies_to: str = "") -> Any:
    """The `max_speed` field of a behavior whose command is bounded (`wbcspec.tasks`)."""
    where = f", for {applies_to}" if applies_to else ""
    return Field(
        default=None,
        le=1e3,
        description=f"Largest speed the behavior's command asks for [{unit}]; a target far away "
        f"is approached at this speed and an unreachable one held at the reachable boundary "
        f"(default {default:g}{where}).",
    )


class BehaviorBase(_Model):
    """Fields common to every behavior."""

    if TYPE_CHECKING:
        target: Any  # declared by each type that has one (read where `_target_layout` is set)

    name: str = Field(
        pattern=_NAME_PATTERN,
        description="Unique name: letters, digits, '_' and '-', not starting with a digit or '-'.",
    )
    type: str = Field(description="Kind of behavior.")
    priority: int = Field(
        ge=0, description="Priority level: 0 is the most important; larger numbers yield."
    )
    weight: FiniteFloat = Field(
        default=1.0, ge=0, le=1e6, description="Weight among behaviors of the same priority."
    )
    gains: AnyGains = Field(
        default=_DEFAULT_GAINS,
        description="Feedback gains: {stiffness, damping} or {frequency, damping_ratio}.",
    )
    start: NonNegative = Field(default=0.0, description="Time at which the behavior starts [s].")
    stop: FiniteFloat | None = Field(
        default=None, description="Time at which the behavior stops [s]; none: never."
    )
    blend: NonNegative = Field(
        default=0.2, description="Duration of the smooth fade in (and out) [s]."
    )

    # Where a `value` target of the type holds a w, x, y, z quaternion (None: it holds none).
    QUATERNION_AT: ClassVar[int | None] = None

    def _target_layout(self) -> tuple[int, str, int, str] | None:
        """A vector target's sizes and their meanings: (value, value meaning, motion, motion
        meaning), the motion being offsets, sine amplitudes and waypoints; None: no vector
        target."""
        return None

    def _problems(self) -> list[Problem]:
        problems = super()._problems()
        if self.stop is not None and self.stop <= self.start:
            problems.append(
                (("stop",), f"must be after start ({self.start:g} s), got {self.stop:g} s")
            )
        layout = self._target_layout()
        if layout is None:
            return problems
        value_size, value_meaning, motion_size, motion_meaning = layout
        problems += _vector_target_problems(
            self.target,
            value_size=value_size,
            value_meaning=value_meaning,
            motion_size=motion_size,
            motion_meaning=motion_meaning,
        )
        if problems or self.QUATERNION_AT is None:
            return problems
        return _normalise_target_quaternion(self.target, first=self.QUATERNION_AT)


def _axes_layout(axes: str) -> tuple[int, str, int, str]:
    """Values and motions of selected world axes: one number per axis."""
    meaning = "one per axis" if len(axes) == 1 else f"one per axis in {quoted(axes)}"
    return len(axes), meaning, len(axes), meaning


class PositionBehavior(BehaviorBase):
    """Move a point of a robot frame to a target position in world."""

    type: Literal["position"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("m/s", 1.0)
    frame: Name = Field(description="Name of a robot site or body.")
    point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0], description="The controlled point, as an offset in the frame [m]."
    )
    axes: Axes = Field(default="xyz", description="World axes that are controlled.")
    target: VectorTarget = Field(
        default="hold", description="Target position [m] of the controlled axes."
    )

    def _target_layout(self) -> tuple[int, str, int, str]:
        return _axes_layout(self.axes)


def _normalise_target_quaternion(target: Any, first: int) -> list[Problem]:
    """Normalises the quaternion stored at ``value[first:first + 4]`` of a value target."""
    if not isinstance(target, VectorValueTarget) or len(target.value) != first + 4:
        return []
    quaternion = _normalised(target.value[first:])
    if quaternion is None:
        return [(("target", "value"), "the quaternion [w, x, y, z] must not be zero")]
    target.value[first:] = quaternion
    return []


class OrientationBehavior(BehaviorBase):
    """Turn a robot frame to a target orientation in world."""

    type: Literal["orientation"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("rad/s", 3.0)
    frame: Name = Field(description="Name of a robot site or body.")
    target: VectorTarget = Field(
        default="hold",
        description="Target orientation: 'value' is a quaternion [w, x, y, z]; offsets, sine "
        "amplitudes and waypoints are rotation vectors [rad] in world axes.",
    )

    QUATERNION_AT: ClassVar[int | None] = 0

    def _target_layout(self) -> tuple[int, str, int, str]:
        return 4, "a quaternion [w, x, y, z]", 3, "a rotation vector [rad]"


class PoseBehavior(BehaviorBase):
    """Move a point of a robot frame to a target position and orientation in world."""

    type: Literal["pose"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("m/s", 1.0, "the position")
    max_angular_speed: Positive | None = Field(
        default=None,
        le=1e3,
        description="Largest rotation speed the behavior's command asks for [rad/s] (default 3.0).",
    )
    frame: Name = Field(description="Name of a robot site or body.")
    point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0], description="The controlled point, as an offset in the frame [m]."
    )
    target: VectorTarget = Field(
        default="hold",
        description="Target pose: 'value' is [x, y, z, w, qx, qy, qz]; offsets, sine amplitudes "
        "and waypoints are 6-vectors: position [m] then rotation vector [rad].",
    )

    QUATERNION_AT: ClassVar[int | None] = 3

    def _target_layout(self) -> tuple[int, str, int, str]:
        return 7, "[x, y, z, w, qx, qy, qz]", 6, "position then rotation vector"


class ComBehavior(BehaviorBase):
    """Move the robot's center of mass to a target position in world."""

    type: Literal["com"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("m/s", 0.3)
    axes: Axes = Field(default="xyz", description="World axes that are controlled.")
    target: VectorTarget = Field(
        default="hold", description="Target position [m] of the controlled axes."
    )

    def _target_layout(self) -> tuple[int, str, int, str]:
        return _axes_layout(self.axes)


def _joint_values_of(target: Any) -> list[tuple[YamlPath, Any]]:
    """The joint values carried by a posture target, with their location."""
    if isinstance(target, JointValueTarget):
        return [(("target", "value"), target.value)]
    if isinstance(target, JointOffsetTarget):
        return [(("target", "offset"), target.offset)]
    if isinstance(target, JointSineTarget):
        found: list[tuple[YamlPath, Any]] = [
            (("target", "sine", "amplitude"), target.sine.amplitude)
        ]
        if target.offset is not None:
            found.append((("target", "offset"), target.offset))
        return found
    if isinstance(target, JointWaypointsTarget):
        return [
            (("target", "waypoints", index, "value"), waypoint.value)
            for index, waypoint in enumerate(target.waypoints)
        ]
    return []


def posture_value_problems(target: Any, joint_names: Sequence[str]) -> list[Problem]:
    """Sizes and joint names of a posture target's values, for the joints it controls.

    The schema checks a behavior that lists its joints; the compiler checks ``joints: all``
    against the robot's joints, with the same messages at the same places.
    """
    problems: list[Problem] = []
    for loc, values in _joint_values_of(target):
        if isinstance(values, list):
            problems += _size_problem(loc, values, len(joint_names), "one per joint")
            continue
        problems += [
            ((*loc, joint), unknown_name_message("joint", joint, joint_names))
            for joint in values
            if joint not in joint_names
        ]
    return problems


class PostureBehavior(BehaviorBase):
    """Move joints to a target configuration."""

    type: Literal["posture"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("rad/s", 3.0, "the fastest joint")
    joints: JointSelection = Field(
        default="all", description="Controlled joints: 'all' or a list of MuJoCo joint names."
    )
    target: PostureTarget = Field(
        default="hold",
        description="Target configuration [rad]; values are lists (one per joint) or joint "
        "name -> value mappings.",
    )

    def _problems(self) -> list[Problem]:
        problems = super()._problems()
        if self.joints == "all":
            return problems  # the joint count is known only with the robot
        problems += _duplicates(self.joints, ("joints",), "joint")
        return problems + posture_value_problems(self.target, self.joints)


class JointLimitsBehavior(BehaviorBase):
    """Keep joints away from their limits."""

    type: Literal["joint_limits"] = Field(description="Kind of behavior.")
    joints: JointSelection = Field(
        default="all", description="Guarded joints: 'all' or a list of MuJoCo joint names."
    )
    margin: Annotated[FiniteFloat, Field(gt=0, le=10)] = Field(
        default=0.15, description="Distance from a limit at which the behavior acts [rad]."
    )
    gains: AnyGains = Field(
        default=_BARRIER_GAINS,
        description="Barrier gains: {stiffness, damping} or {frequency, damping_ratio} "
        "(default 10 Hz, critically damped).",
    )

    def _problems(self) -> list[Problem]:
        problems = super()._problems()
        if self.joints != "all":
            problems += _duplicates(self.joints, ("joints",), "joint")
        return problems


class ObstacleBehavior(BehaviorBase):
    """Keep robot bodies away from obstacles."""

    type: Literal["obstacle"] = Field(description="Kind of behavior.")
    bodies: list[Name] = Field(min_length=1, description="Names of the robot bodies to keep away.")
    obstacles: list[Name] = Field(
        min_length=1, description="Names of obstacles defined under 'obstacles'."
    )
    threshold: Annotated[FiniteFloat, Field(gt=0, le=10)] = Field(
        description="Distance below which the behavior acts [m]."
    )
    gains: AnyGains = Field(
        default=_BARRIER_GAINS,
        description="Barrier gains: {stiffness, damping} or {frequency, damping_ratio} "
        "(default 10 Hz, critically damped).",
    )

    def _problems(self) -> list[Problem]:
        return (
            super()._problems()
            + _duplicates(self.bodies, ("bodies",), "body")
            + _duplicates(self.obstacles, ("obstacles",), "obstacle")
        )


class EffortBehavior(BehaviorBase):
    """Keep joint torques small (a regularization, usually at the lowest priority)."""

    type: Literal["effort"] = Field(description="Kind of behavior.")
    gains: AnyGains | None = Field(default=None, description="Ignored: effort has no feedback.")


def _look_at_form(value: Any) -> str | None:
    if isinstance(value, list):
        return "point"
    return "frame" if isinstance(value, str) else None


LookAtGoal = _tagged_union(
    {"point": Vec3, "frame": Name},
    _look_at_form,
    expected="a point [x, y, z] in world [m] or the name of a robot site or body",
)


class LookAtBehavior(BehaviorBase):
    """Point an axis of a robot frame at a world point or at a point on another frame."""

    type: Literal["look_at"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("1/s, about rad/s", 3.0)
    frame: Name = Field(description="Name of the robot site or body whose axis points.")
    axis: Vec3 = Field(
        default=[1.0, 0.0, 0.0],
        description="The pointing axis in the frame's coordinates (normalised on load).",
    )
    at: LookAtGoal = Field(
        description="What to point at: a point [x, y, z] in world [m], or the name of a robot "
        "site or body (its origin, or 'at_point' on it)."
    )
    at_point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0],
        description="With 'at' a frame: the point looked at, as an offset in that frame [m].",
    )

    def _problems(self) -> list[Problem]:
        problems = super()._problems()
        normalised = _normalised(self.axis)
        if normalised is None:
            problems.append((("axis",), "the axis must not be zero"))
        else:
            self.axis = normalised
        if isinstance(self.at, list) and "at_point" in self.model_fields_set:
            problems.append(
                (("at_point",), "applies when 'at' names a frame, not when it is a point")
            )
        if isinstance(self.at, str) and self.at == self.frame:
            problems.append(
                (
                    ("at",),
                    f"'{self.frame}' cannot look at a point fixed on itself: the direction to "
                    "it never changes",
                )
            )
        return problems


class DistanceBehavior(BehaviorBase):
    """Keep the distance between points on two robot frames at a target [m]."""

    type: Literal["distance"] = Field(description="Kind of behavior.")
    max_speed: Positive | None = _max_speed("m/s", 1.0)
    frame: Name = Field(description="Name of the first robot site or body.")
    point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0], description="The point on the first frame, as an offset [m]."
    )
    to: Name = Field(description="Name of the second robot site or body.")
    to_point: BodyOffset = Field(
        default=[0.0, 0.0, 0.0], description="The point on the second frame, as an offset [m]."
    )
    target: VectorTarget = Field(
        default="hold",
        description="Target distance [m]: 'value' is [d]; offsets, sine amplitudes and "
        "waypoints are one number each.",
    )

    def _target_layout(self) -> tuple[int, str, int, str]:
        return 1, "a distance [m]", 1, "a distance [m]"

    def _problems(self) -> list[Problem]:
        problems = super()._problems()
        if self.frame == self.to and self.point == self.to_point:
            problems.append((("to",), "the two points are the same: their distance is always 0"))
        values = []
        if isinstance(self.target, VectorValueTarget):
            values = [(("target", "value", 0), self.target.value)]
        elif isinstance(self.target, VectorWaypointsTarget) and not self.target.relative:
            values = [
                (("target", "waypoints", index, "value", 0), waypoint.value)
                for index, waypoint in enumerate(self.target.waypoints)
            ]
        problems += [
            (loc, f"a distance must be positive (it has no direction at 0), got {value[0]:g}")
            for loc, value in values
            if len(value) == 1 and value[0] <= 0.0
        ]
        return problems


# Every behavior type is a subclass of BehaviorBase, keyed by its `type` literal, in the order the
# classes are defined: a new type needs its class here and its builder in the compiler.
_BEHAVIOR_MODELS: dict[str, type[BehaviorBase]] = {
    typing.get_args(model.model_fields["type"].annotation)[0]: model
    for model in BehaviorBase.__subclasses__()
}
BEHAVIOR_TYPES = tuple(_BEHAVIOR_MODELS)


def _behavior_type(value: Any) -> str | None:
    if isinstance(value, BehaviorBase):
        return value.type
    # A `type` written as a list or mapping is no type (and unhashable: not a dict key).
    if isinstance(value, dict) and isinstance(value.get("type"), str):
        return value["type"] if value["type"] in _BEHAVIOR_MODELS else None
    return None


Behavior = Annotated[
    functools.reduce(
        operator.or_,
        [Annotated[model, Tag(tag)] for tag, model in _BEHAVIOR_MODELS.items()],
    ),
    Discriminator(
        _behavior_type,
        custom_error_type=_BEHAVIOR_TYPE_ERROR,
        custom_error_message="a behavior needs a 'type', one of: " + ", ".join(BEHAVIOR_TYPES),
    ),
]
"""Any behavior; the model is chosen by the ``type`` field."""


class Limits(_Model):
    """How the joints' ranges and speeds are held (always: every limited joint is bounded)."""

    joint_margin: FiniteFloat = Field(
        default=0.005,
        ge=0.0,
        le=0.2,
        description="Distance inside each joint's range that the bound holds [rad or m]; 0 holds "
        "the range itself.",
    )
    max_joint_speed: FiniteFloat = Field(
        default=8.0,
        gt=0.0,
        le=30.0,
        description="Speed limit of every joint [rad/s or m/s] (a model's own lower velocity "
        "limit is kept); at most the 30 rad/s beyond which a run counts as diverged.",
    )


# Phases are built of the behavior models above; `wbcspec.behavior_file.phases` holds them and their checks.
from wbcspec.behavior_file.phases import Phase, complete_json_schema, sequence_problems  # noqa: E402


class BehaviorFile(_Model):
    """A whole-body controller specification: a robot, a scenario and prioritized behaviors."""

    name: Name = Field(description="Name of the specification.")
    description: str = Field(default="", description="Free text describing the specification.")
    robot: Name = Field(
        default="humanoid",
        description="A bundled robot name, or the path of an MJCF file relative to this file.",
    )
    base: Literal["fixed", "floating"] = Field(
        default="fixed", description="Whether the robot's base is fixed or floating."
    )
    duration: FiniteFloat = Field(gt=0, le=MAX_DURATION, description="Simulated duration [s].")
    rate: FiniteFloat | None = Field(
        default=None,
        description="Control rate [Hz]: a whole number of simulator steps per period, at least "
        "50 Hz; default the fastest such rate not above 1000 Hz (`wbc inspect` lists them).",
    )
    timestep: Annotated[FiniteFloat, Field(ge=1e-5, le=0.01)] | None = Field(
        default=None,
        description="The simulator's step [s], replacing the model's (MuJoCo's `timestep`).",
    )
    controller: ControllerName = Field(
        default="dynamically_consistent",
        description="The controller: the paper's dynamically consistent one or its eq. (28), "
        "or the field's weighted QP (priorities as weights) or hierarchical QP (one QP per "
        "priority, Euclidean metric).",
    )
    initial: Initial = Field(default_factory=Initial, description="Initial state of the robot.")
    obstacles: list[Obstacle] = Field(default=[], description="Static obstacles in the scene.")
    contacts: list[Name | Contact] | None = Field(
        default=None,
        description="The supports (floating base): names of robot sites in flat contact with "
        "the floor, or contact entries (frame, type, friction); none: both feet.",
    )
    pushes: list[Push] = Field(default=[], description="External pushes applied to the robot.")
    limits: Limits = Field(
        default_factory=Limits,
        description="Joint ranges and speeds, held as hard bounds under every behavior.",
    )
    behaviors: list[Behavior] = Field(
        min_length=1, description="The behaviors, in any order (priority decides)."
    )
    phases: list[Phase] = Field(
        default=[],
        description="A sequence: named phases, each changing the stack of the one listed before "
        "it (the first changes 'behaviors') and ending on a condition.",
    )

    @field_validator("behaviors")
    @classmethod
    def _unique_behavior_names(cls, behaviors: list[BehaviorBase]) -> list[BehaviorBase]:
        # A field validator (not a model one) so this runs even when other fields are invalid.
        names = [behavior.name for behavior in behaviors]
        problems = _duplicates(names, (), "behavior name")
        _raise_problems(cls.__name__, [((*loc, "name"), message) for loc, message in problems])
        return behaviors

    @field_validator("obstacles")
    @classmethod
    def _unique_obstacle_names(cls, obstacles: list[Obstacle]) -> list[Obstacle]:
        names = [obstacle.name for obstacle in obstacles]
        problems = _duplicates(names, (), "obstacle name")
        _raise_problems(cls.__name__, [((*loc, "name"), message) for loc, message in problems])
        return obstacles

    def _problems(self) -> list[Problem]:
        obstacle_names = [obstacle.name for obstacle in self.obstacles]
        problems: list[Problem] = []
        for index, behavior in enumerate(self.behaviors):
            if not isinstance(behavior, ObstacleBehavior):
                continue
            problems += [
                (
                    ("behaviors", index, "obstacles", position),
                    unknown_name_message("obstacle", name, obstacle_names),
                )
                for position, name in enumerate(behavior.obstacles)
                if name not in obstacle_names
            ]
        return problems + sequence_problems(self)


# --------------------------------------------------------------------------------------------
# JSON Schema
# --------------------------------------------------------------------------------------------


def behavior_json_schema() -> dict[str, Any]:
    """Returns the JSON Schema of behavior files (for editors and external validators).

    Returns:
        The schema of :class:`BehaviorFile`, with ``$schema`` and ``title`` set.
    """
    schema = BehaviorFile.model_json_schema()
    schema.pop("title", None)
    complete_json_schema(schema)
    # Dialect and title first, for whoever opens the file.
    return {"$schema": JSON_SCHEMA_DIALECT, "title": JSON_SCHEMA_TITLE, **schema}


# --------------------------------------------------------------------------------------------
# Loading with user-facing errors
# --------------------------------------------------------------------------------------------


_ModelT = typing.TypeVar("_ModelT", bound=BaseModel)


def load_behavior_spec(path: Path) -> tuple[BehaviorFile, YamlDocument]:
    """Loads and validates a behavior file.

    Args:
        path: The YAML file.

    Returns:
        The validated specification, and the YAML document (for the positions of its values, to
        locate problems found later, e.g. a frame missing from the robot model).

    Raises:
        SpecError: With one ``file:line:col: field: message`` diagnostic per problem, all of them
            at once.
    """
    document = load_yaml_source(Path(path))
    return validate_behavior_document(document), document


def validate_behavior_document(document: YamlDocument) -> BehaviorFile:
    """Validates a parsed behavior file (or a mapping made from one, such as a sweep's point).

    Args:
        document: The data and where each value was written.

    Returns:
        The validated specification.

    Raises:
        SpecError: With one diagnostic per problem, located through the document.
    """
    return validate_document(BehaviorFile, document)


def validate_document(model: type[_ModelT], document: YamlDocument) -> _ModelT:
    """Validates a parsed YAML file against a model, with the behavior files' error messages.

    Args:
        model: The root model (`BehaviorFile`, or another file format such as a sweep file's).
        document: The data and where each value was written.

    Returns:
        The validated model.

    Raises:
        SpecError: With one ``file:line:col: field: message`` diagnostic per problem.
    """
    try:
        return model.model_validate(document.data)
    except ValidationError as error:
        diagnostics = [_diagnostic(details, document, model) for details in error.errors()]
        raise SpecError(document.file, in_file_order(diagnostics)) from None


def _diagnostic(
    details: ErrorDetails, document: YamlDocument, root: type[BaseModel] | None = None
) -> Diagnostic:
    root = root or BehaviorFile
    path, annotation = _resolve(details["loc"], root)
    try:
        extra_path, message, prefer_key = _message(details, path, annotation, root)
    except Exception:
        # A slip in the wording must never hide the error itself: fall back to pydantic's words.
        extra_path, message, prefer_key = (), details["msg"], False
    path = (*path, *extra_path)
    return Diagnostic(
        location=document.location(path, prefer_key=prefer_key),
        field=".".join(str(part) for part in path),
        message=message,
    )


def _unwrap(annotation: Any) -> tuple[Any, list[Any]]:
    """Strips ``Annotated`` layers, returning the bare type and all their metadata."""
    metadata: list[Any] = []
    while get_origin(annotation) is Annotated:
        annotation, *layer = get_args(annotation)
        for item in layer:
            metadata += item.metadata if isinstance(item, FieldInfo) else [item]
    return annotation, metadata


def _field_annotation(field: FieldInfo) -> Any:
    # Pydantic moves a field's Annotated metadata (length bounds...) out of its annotation.
    if field.metadata:
        return Annotated[(field.annotation, *field.metadata)]
    return field.annotation


def _is_tag_like(element: str | int) -> bool:
    # Our union tags, and the branch names / dict-key markers pydantic puts in locations.
    return isinstance(element, str) and (
        element.startswith(_TAG_PREFIX) or "[" in element or "(" in element
    )


def _step(annotation: Any, element: str | int) -> tuple[Any, bool]:
    """Follows one location element through the type annotations.

    Returns:
        The annotation below, or None when unknown; and whether the element was a union tag
        (which is not part of the YAML path).
    """
    if annotation is None:
        return None, _is_tag_like(element)
    bare, _ = _unwrap(annotation)
    if get_origin(bare) in (Union, UnionType):
        members = [member for member in get_args(bare) if member is not type(None)]
        for member in members:
            tags = [item.tag for item in _unwrap(member)[1] if isinstance(item, Tag)]
            if element in tags:
                return member, True
        if len(members) == 1:  # Optional[X]
            return _step(members[0], element)
        return None, _is_tag_like(element)
    if isinstance(bare, type) and issubclass(bare, BaseModel):
        field = bare.model_fields.get(element) if isinstance(element, str) else None
        return (None if field is None else _field_annotation(field)), False
    if get_origin(bare) is list and isinstance(element, int):
        return get_args(bare)[0], False
    if get_origin(bare) is dict and isinstance(element, str):
        return (None, True) if _is_tag_like(element) else (get_args(bare)[1], False)
    return None, _is_tag_like(element)


def _resolve(loc: Sequence[str | int], root: Any = None) -> tuple[YamlPath, Any]:
    """Turns a pydantic error location into a YAML path, and finds the annotation there."""
    path: list[str | int] = []
    annotation: Any = root or BehaviorFile
    for element in loc:
        annotation, is_tag = _step(annotation, element)
        if not is_tag:
            path.append(element)
    return tuple(path), annotation


def _model_of(annotation: Any) -> type[BaseModel] | None:
    bare, _ = _unwrap(annotation)
    if get_origin(bare) in (Union, UnionType):
        members = [member for member in get_args(bare) if member is not type(None)]
        if len(members) != 1:
            return None
        bare, _ = _unwrap(members[0])
    return bare if isinstance(bare, type) and issubclass(bare, BaseModel) else None


def _format_number(value: Any) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        if value.is_integer() and abs(value) < 1e16:
            return str(int(value))
        return repr(value)
    text = str(value)
    return text if len(text) <= 30 else text[:29] + "…"


def _describe(value: Any) -> str:
    """Words a YAML value for 'got ...' in messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return f"the integer {_format_number(value)}"
    if isinstance(value, float):
        return f"the number {_format_number(value)}"
    if isinstance(value, str):
        return f"the string {quoted(value)}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


_EXPECTED_BY_TYPE = {
    "float_type": "a number",
    "float_parsing": "a number",
    "int_type": "an integer",
    "int_parsing": "an integer",
    "int_from_float": "an integer",
    "string_type": "a string",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "list_type": "a list",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
}
_YAML11_BOOLEANS = {"yes", "no", "on", "off", "y", "n"}
_BOUND_SYMBOLS = {
    "greater_than": ("gt", ">"),
    "greater_than_equal": ("ge", ">="),
    "less_than": ("lt", "<"),
    "less_than_equal": ("le", "<="),
}


def _length_bounds(annotation: Any) -> tuple[int | None, int | None]:
    minimum = maximum = None
    for item in _unwrap(annotation)[1]:
        if isinstance(item, MinLen):
            minimum = item.min_length
        elif isinstance(item, MaxLen):
            maximum = item.max_length
    return minimum, maximum


def _plural(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


def _message(
    details: ErrorDetails, path: YamlPath, annotation: Any, root: Any = None
) -> tuple[YamlPath, str, bool]:
    """Words one pydantic error for a user.

    Returns:
        Elements to append to the path (to point deeper than pydantic did), the message, and
        whether the location is best given at the key rather than the value.
    """
    kind = details["type"]
    value = details["input"]
    context = details.get("ctx") or {}
    if kind == "missing":
        return (), "required field is missing", False
    if kind == "extra_forbidden":
        model = _model_of(_resolve(details["loc"][:-1], root)[1])
        choices = list(model.model_fields) if model is not None else []
        return (), unknown_name_message("field", str(path[-1]), choices), True
    if kind == _PROBLEM_ERROR:
        return (), str(context["message"]), False
    if kind == _BEHAVIOR_TYPE_ERROR:
        return _behavior_type_message(value)
    if kind == _FORM_ERROR and details["msg"] in _FORM_HINTS:
        return _form_message(value, _FORM_HINTS[details["msg"]])
    if kind == "finite_number":
        return (), f"must be a finite number, got {_format_number(value)}", False
    if kind in _EXPECTED_BY_TYPE:
        message = f"expected {_EXPECTED_BY_TYPE[kind]}, got {_describe(value)}"
        if kind == "bool_type" and str(value).lower() in _YAML11_BOOLEANS:
            # YAML 1.1 habits: PyYAML users expect `yes` to be true.
            message += " (in YAML 1.2, only true and false are booleans)"
        return (), message, False
    if kind in _BOUND_SYMBOLS:
        name, symbol = _BOUND_SYMBOLS[kind]
        bound = _format_number(context[name])
        return (), f"must be {symbol} {bound}, got {_format_number(value)}", False
    if kind == "literal_error":
        return (), _literal_message(value, annotation, str(context.get("expected", ""))), False
    if kind in ("too_short", "too_long"):
        return (), _length_message(kind, context, annotation), False
    if kind == "string_too_short":
        return (), "must not be empty", False
    if kind == "string_pattern_mismatch" and context.get("pattern") == _NAME_PATTERN:
        return (
            (),
            (
                "must be a name made of letters, digits, '_' and '-', not starting with a digit or "
                f"'-'; got {_describe(value)}"
            ),
            False,
        )
    if kind == "value_error":
        return (), str(details["msg"]).removeprefix("Value error, "), False
    return (), str(details["msg"]), False


def _literal_message(value: Any, annotation: Any, expected: str) -> str:
    bare, _ = _unwrap(annotation)
    choices = [str(choice) for choice in get_args(bare)] if get_origin(bare) is Literal else []
    if tuple(choices) == AXES_CHOICES:
        return (
            "must be a non-empty subset of 'xyz' in that order, without repeats (x, y, z, xy, "
            f"xz, yz or xyz); got {_describe(value)}"
        )
    listed = ", ".join(quoted(choice) for choice in choices) if choices else expected
    message = f"must be one of {listed}; got {_describe(value)}"
    suggestions = nearest_names(value, choices, n=1) if isinstance(value, str) else []
    return message + (f" (did you mean {quoted(suggestions[0])}?)" if suggestions else "")


def _length_message(kind: str, context: dict[str, Any], annotation: Any) -> str:
    actual = context.get("actual_length")
    if context.get("field_type") == "Dictionary":
        return f"must have at least {_plural(context['min_length'], 'entry')}"
    minimum, maximum = _length_bounds(annotation)
    minimum = minimum if minimum is not None else context.get("min_length")
    maximum = maximum if maximum is not None else context.get("max_length")
    got = f", got {actual}" if actual is not None else ""
    if minimum is not None and minimum == maximum:
        return f"expected exactly {_plural(minimum, 'item')}{got}"
    if kind == "too_short":
        return f"expected at least {_plural(minimum or 1, 'item')}{got}"
    return f"expected at most {_plural(maximum or 0, 'item')}{got}"


def _behavior_type_message(value: Any) -> tuple[YamlPath, str, bool]:
    valid = ", ".join(BEHAVIOR_TYPES)
    if not isinstance(value, dict):
        message = (
            f"expected a behavior (a mapping with 'type', 'name', ...), got {_describe(value)}"
        )
        return (), message, False
    if "type" not in value:
        return ("type",), f"required field is missing (one of: {valid})", False
    behavior_type = value["type"]
    if not isinstance(behavior_type, str):
        return ("type",), f"expected one of: {valid}; got {_describe(behavior_type)}", False
    suggestions = nearest_names(behavior_type, BEHAVIOR_TYPES, n=1)
    hint = f"did you mean {quoted(suggestions[0])}? " if suggestions else ""
    return ("type",), f"unknown behavior type {quoted(behavior_type)} ({hint}valid: {valid})", False


def _form_message(value: Any, hint: _FormHint) -> tuple[YamlPath, str, bool]:
    if not isinstance(value, dict):
        return (), f"expected {hint.expected}; got {_describe(value)}", False
    mixed = [group for group in hint.exclusive if any(key in value for key in group)]
    if len(mixed) > 1:
        groups = " or ".join("{" + ", ".join(group) + "}" for group in mixed)
        return (), f"give either {groups}, not both", False
    for key in value:
        suggestions = nearest_names(str(key), hint.fields, n=1)
        if suggestions:
            message = f"unknown field {quoted(str(key))} (did you mean {quoted(suggestions[0])}?)"
            return (key,), message, True
    keys = format_name_list([str(key) for key in value]) or "none"
    return (), f"expected {hint.expected}; got a mapping with keys: {keys}", False


if __name__ == "__main__":
    # `python -m wbcspec.behavior_file.schema > schema/behavior.schema.json` regenerates the schema file.
    print(json.dumps(behavior_json_schema(), indent=2))
