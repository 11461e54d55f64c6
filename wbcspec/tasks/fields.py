"""The building blocks of behavior specs: the strict model base, bounded numbers, the
hand-discriminated unions, and problems raised at their own locations.

Every behavior type's spec model (`wbcspec.tasks.<type>`) and the file's own models
(`wbcspec.behavior_file.schema`) are made of these; `wbcspec.behavior_file.messages` words the
errors they raise.
"""

from __future__ import annotations

import functools
import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    FiniteFloat,
    Tag,
    ValidationError,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from wbcspec.errors import quoted

# A location in a YAML document, as `wbcspec.behavior_file.yaml_source.YamlPath` (the same type,
# written here so that the task package does not import the file layer).
YamlPath = tuple[str | int, ...]

AXES_CHOICES = ("x", "y", "z", "xy", "xz", "yz", "xyz")
_NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_\-]*$"

# Error types of the problems raised by our own validators; the converter recognises them.
_PROBLEM_ERROR = "wbc_problem"
_FORM_ERROR = "wbc_form"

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


# The tagged unions here are built at run time by `_tagged_union` (pydantic reads them as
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
