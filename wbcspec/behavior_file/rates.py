"""Control rates and gains against them: the rates a simulator step allows, and the gains whose
level's loop, sampled once a control period, is too stiff or diverges."""

from __future__ import annotations

import math

import numpy as np

from wbcspec.behavior_file.messages import located as _error
from wbcspec.behavior_file.schema import BehaviorFile
from wbcspec.behavior_file.yaml_source import YamlDocument
from wbcspec.errors import Diagnostic
from wbcspec.tasks import behavior_type

# A controlled level behaves as a unit mass; its discrete-time loop stays well damped while the
# natural frequency is a small fraction of the control rate.
MAX_FREQUENCY_FRACTION_OF_RATE = 0.05
# Control rates [Hz]: never below MIN_RATE (a period over 20 ms makes a behavior's feedback a
# coarse staircase); by default the fastest of whole simulator steps not above DEFAULT_MAX_RATE.
MIN_RATE = 50.0
DEFAULT_MAX_RATE = 1000.0
# A level's sampled loop whose error grows by more than this fraction a period is refused.
MAX_GROWTH_PER_PERIOD = 0.01
# A written rate this close (relative) to a whole-step rate is that rate (333.33 Hz for 3 ms).
RATE_TOLERANCE = 1e-4


def check_gains(spec: BehaviorFile, rate: float, document: YamlDocument) -> list[Diagnostic]:
    warnings = []
    limit = MAX_FREQUENCY_FRACTION_OF_RATE * rate
    # Critical damping at the highest frequency allowed: 2 ω_max [1/s].
    damping_limit = 2.0 * 2.0 * math.pi * limit
    for index, behavior in enumerate(spec.behaviors):
        if not behavior_type(behavior.type).has_gains:
            continue
        stiffness, damping = behavior.gains.stiffness_damping()
        frequency = math.sqrt(stiffness) / (2.0 * math.pi)
        if sampled_loop_unstable(stiffness, damping, 1.0 / rate):
            warnings.append(
                _error(
                    document,
                    ("behaviors", index, "gains"),
                    f"gains unstable at the {rate:g} Hz control rate: K_p dt² = "
                    f"{stiffness / rate**2:.3g} and K_d dt = {damping / rate:.3g} make the "
                    "level's loop, sampled once a period, diverge (keep the frequency below "
                    f"{limit:.0f} Hz and the damping below {damping_limit:.0f} 1/s)",
                )
            )
        elif frequency > limit or damping > damping_limit:
            warnings.append(
                _error(
                    document,
                    ("behaviors", index, "gains"),
                    f"gains too stiff for the {rate:g} Hz control rate: natural frequency "
                    f"{frequency:.1f} Hz, damping {damping:.0f} 1/s (keep the frequency below "
                    f"{limit:.0f} Hz and the damping below {damping_limit:.0f} 1/s)",
                    "warning",
                )
            )
    return warnings


def sampled_loop_unstable(stiffness: float, damping: float, period: float) -> bool:
    """Whether a unit-mass level with these gains diverges when its command is held over each
    control period (the acceleration a = −K_p e − K_d ė is computed once a period).

    Over a period T the held acceleration moves (e, ė) by the matrix
    [[1 − K_p T²/2, T − K_d T²/2], [−K_p T, 1 − K_d T]]; the loop diverges when an eigenvalue
    leaves the unit circle. Holding the command adds a lag that an undamped loop turns into a
    slow growth at any rate, so the loop counts as diverging when its error grows by more than
    `MAX_GROWTH_PER_PERIOD` a period: critically damped from ω T = 1.004, undamped from
    ω T = 0.2.
    """
    kp, kd = stiffness * period**2, damping * period
    step = np.array([[1.0 - kp / 2.0, 1.0 - kd / 2.0], [-kp, 1.0 - kd]])
    return bool(np.max(np.abs(np.linalg.eigvals(step))) > 1.0 + MAX_GROWTH_PER_PERIOD)


def allowed_rates(timestep: float) -> list[float]:
    """The control rates a simulator step allows [Hz], fastest first: one control period of
    n whole steps, 1 / (n timestep), down to `MIN_RATE`."""
    slowest = max(1, math.floor(1.0 / (MIN_RATE * timestep) + 1e-9))
    return [1.0 / (steps * timestep) for steps in range(1, slowest + 1)]


def default_rate(timestep: float) -> float:
    """The fastest rate of whole simulator steps not above `DEFAULT_MAX_RATE` [Hz]."""
    steps = max(1, math.ceil(1.0 / (DEFAULT_MAX_RATE * timestep) - 1e-9))
    return 1.0 / (steps * timestep)


def _rate_list(rates: list[float]) -> str:
    return ", ".join(f"{rate:.6g}" for rate in rates) + " Hz"


def control_substeps(rate: float | None, timestep: float) -> int:
    """Simulator steps per control period for a rate (None: `default_rate`): the one place
    where a control rate is checked.

    A rate within `RATE_TOLERANCE` (relative) of a whole-step rate is taken as that rate, so
    that 333.33 Hz means three 3 ms steps.

    Raises:
        ValueError: the rate is no whole number of steps, or outside [MIN_RATE, 1 / timestep];
            the message lists the valid rates near it.
    """
    step_words = f"the simulator's {timestep * 1e3:g} ms steps"
    rates = allowed_rates(timestep)
    if 1.0 / timestep < MIN_RATE:
        raise ValueError(
            f"{step_words} allow no control rate of {MIN_RATE:g} Hz or more (one step is "
            f"{1.0 / timestep:.6g} Hz); set a shorter `timestep`"
        )
    if rate is None:
        rate = default_rate(timestep)
    if not rates[-1] * (1 - RATE_TOLERANCE) <= rate <= rates[0] * (1 + RATE_TOLERANCE):
        raise ValueError(
            f"{rate:g} Hz is outside the rates {step_words} allow: from {rates[-1]:.6g} Hz "
            f"({len(rates)} steps) to {rates[0]:.6g} Hz (one step)"
        )
    steps = 1.0 / (rate * timestep)
    nearest = max(1, round(steps))
    if abs(nearest / steps - 1.0) <= RATE_TOLERANCE:
        return nearest
    index = min(range(len(rates)), key=lambda i: abs(rates[i] - rate))
    near = rates[max(0, index - 2) : index + 3]
    raise ValueError(
        f"{rate:g} Hz is {steps:.4g} of {step_words}: a control period must be a whole number "
        f"of them; valid rates near it: {_rate_list(near)}"
    )
