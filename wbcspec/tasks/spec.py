"""The fields every behavior has (`BehaviorBase`), and what a type's spec model declares on it."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

from pydantic import Field, FiniteFloat

from wbcspec.errors import quoted
from wbcspec.tasks.fields import _NAME_PATTERN, NonNegative, Problem, _Model, _normalised
from wbcspec.tasks.targets import (
    _DEFAULT_GAINS,
    AnyGains,
    VectorValueTarget,
    _vector_target_problems,
)

# The tagged unions are built at run time by `_tagged_union` (pydantic reads them as types); a
# static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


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


def _normalise_target_quaternion(target: Any, first: int) -> list[Problem]:
    """Normalises the quaternion stored at ``value[first:first + 4]`` of a value target."""
    if not isinstance(target, VectorValueTarget) or len(target.value) != first + 4:
        return []
    quaternion = _normalised(target.value[first:])
    if quaternion is None:
        return [(("target", "value"), "the quaternion [w, x, y, z] must not be zero")]
    target.value[first:] = quaternion
    return []
