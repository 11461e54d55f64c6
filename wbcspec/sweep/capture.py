"""The capture-point bound of a standing file's initial stance, per push direction: what a
push-recovery sweep is measured against.

    python -m wbcspec.sweep.capture behaviors/standing/balance.yaml [STEP_DEG]

prints, for each direction every STEP_DEG (default 22.5), the distance d from the centre of mass's
ground projection to the support polygon's edge along the push, and the largest impulse
m ω₀ d [N s] (ω₀ = √(g / h), h the centre of mass's height above the soles) whose capture point
stays inside the polygon (`wbcspec.supports.CaptureBound`).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from wbcspec.supports import CaptureBound, capture_bounds, sole_corners, support_polygon

__all__ = ["stance_capture_bounds"]


def stance_capture_bounds(path: Path | str, step_deg: float = 22.5) -> list[CaptureBound]:
    """The capture-point bound at a floating-base file's initial state, every `step_deg`."""
    from wbcspec.behavior_file.compiler import compile_behavior
    from wbcspec.state import RobotState
    from wbcspec.supports import support_frame_id

    compiled = compile_behavior(path)
    robot = compiled.robot
    if not robot.floating:
        raise ValueError(f"{path}: a fixed base has no stance to push")
    supports = compiled.build_controller().supports
    state = RobotState(robot)
    state.update(compiled.initial_q, np.zeros(robot.nv), 0.0)
    corners = []
    for task in supports:
        placement = state.frame_placement(support_frame_id(task))
        corners.append(sole_corners(task.sole, placement.rotation, placement.translation))
    stacked = np.vstack(corners)
    mass = float(sum(inertia.mass for inertia in robot.model.inertias))
    count = round(360.0 / step_deg)
    angles = tuple(step_deg * index for index in range(count))
    ground = float(stacked[:, 2].mean())
    return capture_bounds(mass, state.com, support_polygon(stacked), ground, angles)


if __name__ == "__main__":
    step = float(sys.argv[2]) if len(sys.argv) > 2 else 22.5
    bounds = stance_capture_bounds(sys.argv[1], step)
    sys.stdout.write(
        json.dumps(
            [
                {
                    "angle_deg": bound.angle,
                    "distance_m": round(bound.distance, 4),
                    "velocity_mps": round(bound.velocity, 3),
                    "impulse_Ns": round(bound.impulse, 2),
                }
                for bound in bounds
            ],
            indent=1,
        )
        + "\n"
    )
