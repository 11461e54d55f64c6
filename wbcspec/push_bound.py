"""The largest pelvis push a standing file holds per direction, against its capture-point bound.

``python -m wbcspec.push_bound FILE [--steps N]`` replaces the file's pushes by one 0.2 s push
at the pelvis, 0.5 s into a 3 s run, from every 45° (0° forwards, 90° to the left), and bisects
its impulse as a fraction of the direction's bound (`wbcspec.behavior_file.compiler.capture_bounds_at_start`)
over [0, 1.2]. A push is held when the robot neither falls nor diverges, no support moves 1 cm
or more, and no tick plans a wrench that pulls on the floor or leaves the friction cone.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from wbcspec.behavior_file.compiler import Push, capture_bounds_at_start, compile_behavior
from wbcspec.runner import run_behavior

PUSH_DURATION = 0.2  # [s]
PUSH_START = 0.5  # [s]
RUN_DURATION = 3.0  # [s]
FEET_MOVED = 0.01  # [m]


def holds(compiled, angle: float, impulse: float) -> bool:
    """Whether the file holds a pelvis push of `impulse` [N s] towards `angle` [deg]."""
    direction = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle)), 0.0])
    force = impulse / PUSH_DURATION * direction
    compiled.pushes = [Push("pelvis_link", force, PUSH_START, PUSH_DURATION, np.zeros(3))]
    metrics = run_behavior(compiled, duration=RUN_DURATION).metrics
    supports = metrics["supports"]
    return (
        not metrics["fell"]
        and not metrics["diverged"]
        and max(supports["max_displacement_m"].values()) < FEET_MOVED
        and supports["unilateral_violation_ticks"] == 0
        and supports["friction_violation_ticks"] == 0
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("file")
    parser.add_argument("--steps", type=int, default=6, help="bisection steps per direction")
    arguments = parser.parse_args()
    compiled = compile_behavior(arguments.file)
    bounds, omega, height = capture_bounds_at_start(compiled)
    print(f"{arguments.file}: CoM {height:.3f} m high, ω0 {omega:.2f} 1/s")
    print("| direction | bound [N s] | largest held [N s] | held / bound |")
    print("|---|---|---|---|")
    for bound in bounds:
        low, high = 0.0, 1.2
        for _ in range(arguments.steps):
            middle = 0.5 * (low + high)
            if holds(compiled, bound.angle, middle * bound.impulse):
                low = middle
            else:
                high = middle
        print(
            f"| {bound.angle:g}° | {bound.impulse:.1f} | {low * bound.impulse:.1f} | {low:.2f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
