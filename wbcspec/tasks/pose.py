"""`pose`: a point on a frame and the frame's orientation, [position; rotation vector]."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from wbcspec.state import RobotState
from wbcspec.tasks.base import Task
from wbcspec.tasks.orientation import OrientationTask
from wbcspec.tasks.position import PointTask


class PoseTask(Task):
    """Position of a point on a frame and the frame's orientation: [position; rotation vector].

    Args:
        frame_id: Pinocchio frame.
        point: the point in the frame's coordinates [m].
        absolute: optional constant absolute orientation (3 x 3); the position part of such a
            target is the trajectory's.
    """

    type_name = "pose"
    unit = "m+rad"
    default_max_speed = PointTask.default_max_speed

    def __init__(
        self,
        name: str,
        frame_id: int,
        point: np.ndarray | None = None,
        absolute: np.ndarray | None = None,
        max_angular_speed: float | None = None,
        **kwargs,
    ) -> None:
        super().__init__(name, 6, **kwargs)
        self.max_angular_speed = (
            OrientationTask.default_max_speed if max_angular_speed is None else max_angular_speed
        )
        gains = {"stiffness": self.stiffness, "damping": self.damping}
        self.translation = PointTask(name, frame_id, point, "xyz", **gains)
        self.rotation = OrientationTask(name, frame_id, absolute, **gains)

    def speed_groups(self) -> list[tuple[slice, float, float]]:
        """The position [m/s] and the rotation [rad/s] are bounded apart."""
        groups = []
        for rows, limit in ((slice(0, 3), self.max_speed), (slice(3, 6), self.max_angular_speed)):
            if limit is not None and math.isfinite(limit):
                groups.append((rows, limit, 2.0))
        return groups

    def start_value(self, state: RobotState) -> np.ndarray:
        return np.concatenate(
            (self.translation.start_value(state), self.rotation.start_value(state))
        )

    def compute_jacobian(self, state: RobotState) -> np.ndarray:
        if self.translation.point is None:
            # The frame's own [linear; angular] Jacobian, in one call (supports use this).
            return state.frame_jacobian(self.translation.frame_id)
        return np.vstack(
            (self.translation.compute_jacobian(state), self.rotation.compute_jacobian(state))
        )

    def compute_drift(self, state: RobotState) -> np.ndarray:
        if self.translation.point is None:
            return state.frame_drift(self.translation.frame_id)
        return np.concatenate(
            (self.translation.compute_drift(state), self.rotation.compute_drift(state))
        )

    def compute_error(self, state: RobotState, reference: np.ndarray) -> np.ndarray:
        if self.translation.point is None:
            # One read of the frame's placement for both parts (supports take this path).
            placement = state.frame_placement(self.translation.frame_id)
            error = np.empty(6)
            error[:3] = reference[:3] - placement.translation
            target = self.rotation.reference_rotation(reference[3:])
            error[3:] = pin.log3(target @ placement.rotation.T)
            return error
        return np.concatenate(
            (
                self.translation.compute_error(state, reference[:3]),
                self.rotation.compute_error(state, reference[3:]),
            )
        )
