"""Gains and targets of behavior specs, and the trajectories the targets compile to."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, FiniteFloat

from wbcspec.tasks.fields import (
    Frequencies,
    JointValues,
    Name,
    NonNegative,
    Phases,
    Problem,
    Vector,
    YamlPath,
    _Model,
    _tagged_union,
)
from wbcspec.trajectories import Constant, Hold, MinimumJerk, Sine, Trajectory

# The tagged unions are built at run time by `_tagged_union` (pydantic reads them as types); a
# static checker sees values, so their use in annotations is not checked here.
# pyright: reportInvalidTypeForm=false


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


def target_kind(target) -> str:
    """The form of a target: "hold", "value", "offset", "sine", "waypoints" or "keyframe"."""
    if target is None or isinstance(target, str):
        return "hold"
    return target.form


def vector_trajectory(target, dim: int) -> Trajectory:
    """Trajectory of a vector target, whose sizes the schema has checked (a frequency or phase
    may be one number for all components)."""

    def vector(values) -> np.ndarray:
        return np.broadcast_to(np.asarray(values, dtype=float), (dim,)).copy()

    kind = target_kind(target)
    if kind == "value":
        return Constant(vector(target.value))
    if kind == "offset":
        return Constant(vector(target.offset), relative=True)
    if kind == "sine":
        sine = target.sine
        offset = np.zeros(dim) if target.offset is None else vector(target.offset)
        return Sine(vector(sine.amplitude), vector(sine.frequency), vector(sine.phase), offset)
    if kind == "waypoints":
        values = [vector(point.value) for point in target.waypoints]
        times = [point.time for point in target.waypoints]
        return MinimumJerk(times, values, relative=target.relative)
    return Hold()
