"""Reference trajectories of behavior coordinates, with analytic velocity and acceleration.

Every trajectory is sampled at ``tau``, the time since its behavior started [s], and returns
``(x, ẋ, ẍ)``. Trajectories that are defined relative to the behavior's value at its start
receive that value through `bind` before the first sample.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import ArrayLike

Sample = tuple[np.ndarray, np.ndarray, np.ndarray]


class Trajectory(ABC):
    """A reference x(τ) of fixed dimension.

    Attributes:
        constant: the reference does not move (ẋ = ẍ = 0 at every τ): a task then reads the
            reference alone (`value_at`) and commands the PD term without feed-forward.
    """

    constant = False

    def __init__(self) -> None:
        self.origin: np.ndarray | None = None

    def bind(self, origin: np.ndarray) -> None:
        """Record the behavior's value at its start (used by relative trajectories)."""
        self.origin = np.array(origin, dtype=float)

    @abstractmethod
    def sample(self, tau: float) -> Sample:
        """Reference position, velocity and acceleration at τ [s] after the behavior's start."""

    def value_at(self, tau: float) -> np.ndarray:
        """The reference position alone at τ [s]."""
        return self.sample(tau)[0]

    def _origin(self) -> np.ndarray:
        if self.origin is None:
            raise RuntimeError("trajectory sampled before its start value was bound")
        return self.origin


class Hold(Trajectory):
    """Keep the value the behavior had when it started."""

    constant = True

    def value_at(self, tau: float) -> np.ndarray:
        return self._origin()

    def sample(self, tau: float) -> Sample:
        origin = self._origin()
        zero = np.zeros_like(origin)
        return origin, zero, zero


class Constant(Trajectory):
    """A fixed set-point; ``relative`` makes it an offset from the start value.

    An absolute value's NaN coordinates hold their start value (a set-point for some of a
    behavior's coordinates).
    """

    constant = True

    def __init__(self, value: ArrayLike, relative: bool = False) -> None:
        super().__init__()
        self.value = np.array(value, dtype=float)
        self.relative = relative
        self._held = np.isnan(self.value)
        self._holds_some = bool(self._held.any())

    def value_at(self, tau: float) -> np.ndarray:
        if self.relative:
            return self._origin() + self.value
        return np.where(self._held, self._origin(), self.value) if self._holds_some else self.value

    def sample(self, tau: float) -> Sample:
        value = self.value_at(tau)
        zero = np.zeros_like(value)
        return value, zero, zero


class Sine(Trajectory):
    """x = x₀ + c + a ⊙ (sin(2π f τ + φ) − sin φ): starts at x₀ + c and oscillates about it.

    Args:
        amplitude: a per coordinate.
        frequency: f per coordinate [Hz].
        phase: φ per coordinate [rad].
        offset: c per coordinate, added to the start value.
    """

    def __init__(
        self,
        amplitude: ArrayLike,
        frequency: ArrayLike,
        phase: ArrayLike,
        offset: ArrayLike,
    ) -> None:
        super().__init__()
        self.amplitude = np.array(amplitude, dtype=float)
        self.angular_frequency = 2.0 * math.pi * np.array(frequency, dtype=float)
        self.phase = np.array(phase, dtype=float)
        self.offset = np.array(offset, dtype=float)
        # The factors that do not change with τ, formed once (the same operations as per sample).
        self._velocity_amplitude = self.amplitude * self.angular_frequency
        self._acceleration_amplitude = -self.amplitude * self.angular_frequency**2
        self._centre: np.ndarray | None = None

    def bind(self, origin: np.ndarray) -> None:
        super().bind(origin)
        self._centre = self._origin() + self.offset - self.amplitude * np.sin(self.phase)

    def sample(self, tau: float) -> Sample:
        centre = self._centre
        if centre is None:
            raise RuntimeError("trajectory sampled before its start value was bound")
        angle = self.angular_frequency * tau + self.phase
        sine = np.sin(angle)
        x = centre + self.amplitude * sine
        xd = self._velocity_amplitude * np.cos(angle)
        xdd = self._acceleration_amplitude * sine
        return x, xd, xdd


class MinimumJerk(Trajectory):
    """Rest-to-rest minimum-jerk segments through waypoints, then hold the last one.

    The first segment starts from the behavior's start value at τ = 0 (unless the first waypoint
    is at τ = 0). Each segment follows s(u) = 10u³ − 15u⁴ + 6u⁵, u = (τ − τ₀)/(τ₁ − τ₀), so
    velocity and acceleration are zero at every waypoint.

    Args:
        times: strictly increasing waypoint times [s] after the start.
        values: waypoint values, one row per waypoint; a NaN keeps that coordinate where the
            previous waypoint put it (at its start value before the first).
        relative: values are offsets from the start value.
    """

    def __init__(self, times: ArrayLike, values: ArrayLike, relative: bool = False) -> None:
        super().__init__()
        self.times = np.array(times, dtype=float)
        self.values = np.array(values, dtype=float)
        self.relative = relative
        self._knots: tuple[np.ndarray, np.ndarray] | None = None

    def bind(self, origin: np.ndarray) -> None:
        super().bind(origin)
        values = self.values + self.origin if self.relative else self.values.copy()
        previous = self.origin
        for row in values:
            row[:] = np.where(np.isnan(row), previous, row)
            previous = row
        times = self.times
        if times[0] > 0.0:
            times = np.concatenate(([0.0], times))
            values = np.vstack((self._origin(), values))
        self._knots = (times, values)

    def sample(self, tau: float) -> Sample:
        if self._knots is None:
            raise RuntimeError("trajectory sampled before its start value was bound")
        times, values = self._knots
        zero = np.zeros(values.shape[1])
        if tau >= times[-1]:
            return values[-1], zero, zero
        if tau <= times[0]:
            return values[0], zero, zero
        segment = int(np.searchsorted(times, tau, side="right")) - 1
        start_time, end_time = times[segment], times[segment + 1]
        span = end_time - start_time
        u = (tau - start_time) / span
        s = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
        ds = 30.0 * u**2 * (1.0 - u) ** 2 / span
        dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / span**2
        delta = values[segment + 1] - values[segment]
        return values[segment] + s * delta, ds * delta, dds * delta


def smoothstep(u: float) -> float:
    """C² ramp from 0 (u ≤ 0) to 1 (u ≥ 1): 10u³ − 15u⁴ + 6u⁵."""
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def smoothstep_array(u: np.ndarray) -> np.ndarray:
    """Element-wise `smoothstep`."""
    # np.clip's values, without its dispatch (which costs more than the rest on a few rows).
    u = np.minimum(np.maximum(u, 0.0), 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


class Schedule:
    """When a behavior acts: blends in over [start, start + blend], out over [stop − blend, stop].

    Args:
        start: time the behavior starts entering [s].
        stop: time the behavior has fully left [s], or None for never.
        blend: duration of each smooth transition [s]; 0 switches instantly.
    """

    def __init__(self, start: float = 0.0, stop: float | None = None, blend: float = 0.0) -> None:
        self.start = start
        self.stop = stop
        self.blend = blend

    def activation(self, time: float) -> float:
        """Activation in [0, 1] at ``time`` [s]."""
        if time < self.start or (self.stop is not None and time >= self.stop):
            return 0.0
        if self.blend <= 0.0:
            return 1.0
        # Starting at t = 0 means "from the beginning": no ramp for behaviors already there.
        entering = 1.0 if self.start <= 0.0 else smoothstep((time - self.start) / self.blend)
        leaving = 1.0 if self.stop is None else smoothstep((self.stop - time) / self.blend)
        return min(entering, leaving)
