"""MuJoCo simulation of a robot, read and driven in Pinocchio's state convention."""

from __future__ import annotations

import mujoco
import numpy as np

from wbcspec.robot import Robot


def contact_forces(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """Active contacts: their world positions [m] and forces [N, world axes] (count x 3 each).

    MuJoCo gives each force in its contact's frame, normal first; the force is the one the first
    geom exerts on the second.
    """
    count = data.ncon
    positions = np.array(data.contact.pos[:count], dtype=float).reshape(count, 3)
    frames = np.array(data.contact.frame[:count], dtype=float).reshape(count, 3, 3)
    forces = np.empty((count, 3))
    wrench = np.zeros(6)
    for index in range(count):
        mujoco.mj_contactForce(model, data, index, wrench)
        forces[index] = frames[index].T @ wrench[:3]
    return positions, forces


class Simulator:
    """Steps MuJoCo with actuator torques; reports the state as Pinocchio (q, v).

    Args:
        robot: the robot (its MuJoCo model is simulated).
        substeps: MuJoCo steps per control tick (the control period is substeps x timestep).
    """

    def __init__(self, robot: Robot, substeps: int = 1) -> None:
        self.robot = robot
        self.model = robot.mj_model
        self.data = mujoco.MjData(self.model)
        self.substeps = substeps
        # `Robot.torque_to_ctrl`'s gather and division, written straight into the data's ctrl
        # (a view of its memory, bound once).
        self._actuated = robot.actuator_dof
        self._gear = robot.actuator_gear
        self._ctrl = self.data.ctrl

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Set the state (Pinocchio convention) at time 0 and clear applied forces."""
        mujoco.mj_resetData(self.model, self.data)
        qpos, qvel = self.robot.to_mujoco(q, np.zeros(self.robot.nv) if v is None else v)
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    def reset_keyframe(self, name: str) -> None:
        q, v = self.robot.keyframe(name)
        self.reset(q, v)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current (q, v) in Pinocchio's convention."""
        return self.robot.from_mujoco(self.data.qpos, self.data.qvel)

    def step(self, torque: np.ndarray) -> None:
        """Apply the generalized torque (actuated coordinates) through ``ctrl`` for one tick.

        Torques pass through the actuators, so MuJoCo's ``ctrlrange`` clamps them as it would a
        real motor's limit.
        """
        np.divide(torque[self._actuated], self._gear, out=self._ctrl)
        mujoco.mj_step(self.model, self.data, self.substeps)

    def add_force(self, body: str, force: np.ndarray, point: np.ndarray | None = None) -> None:
        """Add a force [N, world axes] at a point of the body (its frame, [m]) to what it bears.

        MuJoCo applies external wrenches at the body's centre of mass, so a force elsewhere
        comes with the moment (p − c) × f about it [N m]. It stays applied until
        `clear_wrenches`.
        """
        body_id = self.robot.mj_body_id(body)
        if body_id < 0:
            raise KeyError(body)
        data = self.data
        force = np.asarray(force, dtype=float)
        data.xfrc_applied[body_id, :3] += force
        if point is not None and np.any(point):
            world_point = data.xpos[body_id] + data.xmat[body_id].reshape(3, 3) @ point
            data.xfrc_applied[body_id, 3:] += np.cross(world_point - data.xipos[body_id], force)

    def clear_wrenches(self) -> None:
        self.data.xfrc_applied[:] = 0.0

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far, by name."""
        found = {}
        for index in range(len(self.data.warning)):
            count = int(self.data.warning[index].number)
            if count:
                found[mujoco.mjtWarning(index).name] = count
        return found
