"""The robot's dynamic state at one control tick, computed once and shared by every task."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin

from wbcspec.core import DEFAULT_CORE, CoreName, kernels
from wbcspec.robot import Robot

_REVISIONS = itertools.count(1)


class RobotState:
    """Kinematics and dynamics of the robot at (q, v), in Pinocchio's conventions.

    After `update(q, v)` the attributes hold:

    * ``mass_matrix`` A(q) (n x n, armature included) and ``bias`` h = b + g − τ_passive, with
      τ_passive = −K (q − q_s) − D v the joint springs and dampers MuJoCo applies in
      ``qfrc_passive`` (`Robot.passive_force`), so that A v̇ + h = Γ.
    * ``whitening`` W = L⁻ᵀ, L the Cholesky factor of A: a square root with W Wᵀ = A⁻¹. In the
      whitened coordinates ũ = Wᵀ Γ the A⁻¹-weighted projections of the operational space
      formulation become orthogonal projections (see `wbcspec.control.kernels`). ``mass_whitening``
      A W = L comes with it. ``inverse_mass_matrix`` A⁻¹ = W Wᵀ, formed when first asked for.
    * frame placements, joint Jacobians and the *drift* accelerations (joint accelerations set to
      zero), from which tasks read ``J`` and ``J̇ v``; the centre of mass, its Jacobian and drift
      when ``with_com``.

    A frame's Jacobian, velocity, drift and placement are read from Pinocchio's data on first
    use at a state and kept until the next `update`, so that the tasks and supports sharing a
    frame (a hand's position and orientation, an obstacle row and the point task on its body)
    make one Pinocchio call per frame and quantity per tick. The arrays handed out are shared:
    callers must not write into them.

    `update` makes these Pinocchio calls, in this order:
    ``crba``, ``nonLinearEffects``, ``forwardKinematics(q, v, 0)``, ``computeJointJacobians``,
    ``updateFramePlacements``, [``centerOfMass(ACCELERATION)``, ``jacobianCenterOfMass``];
    then one dense Cholesky factorization of A and a triangular solve for W (`wbcspec.core`'s
    ``whiten``, compiled or through eigenpy).

    Args:
        robot: the robot whose Pinocchio model to evaluate.
        with_com: also compute centre-of-mass quantities (a CoM task needs them).
        core: the implementation of the whitening (`wbcspec.core`).
    """

    def __init__(self, robot: Robot, with_com: bool = True, core: CoreName = DEFAULT_CORE) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.with_com = with_com
        self.nv = robot.nv
        self._zero_acceleration = np.zeros(robot.nv)
        self._passive = robot.has_passive_forces
        # Pinocchio's centre of mass leaves out the inertia attached to the universe (a welded
        # root body); the robot's CoM includes it, so that mass is added back as a fixed point.
        moving_mass = sum(inertia.mass for inertia in robot.model.inertias[1:])
        fixed = robot.model.inertias[0]
        self._com_moving_fraction = moving_mass / (moving_mass + fixed.mass)
        self._com_fixed_part = fixed.mass * fixed.lever / (moving_mass + fixed.mass)
        self.time = 0.0
        # Tells states apart for the tasks that cache per-state work: unique over every update of
        # every RobotState in the process (a state's id is not: a new state may reuse a freed
        # one's, with the same count of updates).
        self.revision = next(_REVISIONS)
        self.q = pin.neutral(robot.model)
        self.v = np.zeros(robot.nv)
        self.mass_matrix = np.eye(robot.nv)
        self.bias = np.zeros(robot.nv)
        self.core: CoreName = core
        self._whiten = kernels(core).whiten
        self._inverse_mass_matrix: np.ndarray | None = np.eye(robot.nv)
        self.whitening = np.eye(robot.nv)
        self.mass_whitening = np.eye(robot.nv)
        self.com = np.zeros(3)
        self.com_velocity = np.zeros(3)
        self.com_drift = np.zeros(3)
        self.com_jacobian = np.zeros((3, robot.nv))
        # Per frame id, what was read of it at this state (emptied by `update`).
        self._frame_jacobians: dict[int, np.ndarray] = {}
        self._frame_velocities: dict[int, np.ndarray] = {}
        self._frame_drifts: dict[int, np.ndarray] = {}
        self._frame_rotations: dict[int, np.ndarray] = {}
        self._frame_translations: dict[int, np.ndarray] = {}

    def update(self, q: np.ndarray, v: np.ndarray, time: float = 0.0) -> None:
        """Evaluate everything at (q, v).

        Args:
            q: configuration (Pinocchio convention, size nq).
            v: generalized velocity (size nv).
            time: simulation time [s] (targets and blends read it).
        """
        model, data = self.model, self.data
        self.time = time
        self.revision = next(_REVISIONS)
        self._frame_jacobians.clear()
        self._frame_velocities.clear()
        self._frame_drifts.clear()
        self._frame_rotations.clear()
        self._frame_translations.clear()
        self.q = q
        self.v = v
        self.mass_matrix = pin.crba(model, data, q)
        self.bias = pin.nonLinearEffects(model, data, q, v)
        if self._passive:
            self.bias = self.bias - self.robot.passive_force(q, v)
        pin.forwardKinematics(model, data, q, v, self._zero_acceleration)
        pin.computeJointJacobians(model, data)
        pin.updateFramePlacements(model, data)
        if self.with_com:
            fraction = self._com_moving_fraction
            com = pin.centerOfMass(model, data, pin.KinematicLevel.ACCELERATION, False)
            self.com = fraction * com + self._com_fixed_part
            self.com_velocity = fraction * data.vcom[0]
            self.com_drift = fraction * data.acom[0]
            self.com_jacobian = fraction * pin.jacobianCenterOfMass(model, data, False)
        positive, self.whitening, self.mass_whitening = self._whiten(self.mass_matrix)
        if not positive:
            raise ValueError("the mass matrix is not positive definite at this state")
        self._inverse_mass_matrix = None

    @property
    def inverse_mass_matrix(self) -> np.ndarray:
        """A⁻¹ [1/kg, 1/(kg m²)] at the state."""
        if self._inverse_mass_matrix is None:
            self._inverse_mass_matrix = self.whitening @ self.whitening.T
        return self._inverse_mass_matrix

    # --- frame quantities (valid after update) -----------------------------------------------

    def frame_placement(self, frame_id: int) -> pin.SE3:
        """The frame's placement in world (Pinocchio's, read live: prefer `frame_rotation` and
        `frame_translation`, kept per state)."""
        return self.data.oMf[frame_id]

    def frame_rotation(self, frame_id: int) -> np.ndarray:
        """3 x 3 rotation of the frame's axes in world."""
        rotation = self._frame_rotations.get(frame_id)
        if rotation is None:
            rotation = self._frame_rotations[frame_id] = self.data.oMf[frame_id].rotation
        return rotation

    def frame_translation(self, frame_id: int) -> np.ndarray:
        """Position of the frame's origin in world [m]."""
        translation = self._frame_translations.get(frame_id)
        if translation is None:
            translation = self._frame_translations[frame_id] = self.data.oMf[frame_id].translation
        return translation

    def frame_jacobian(self, frame_id: int) -> np.ndarray:
        """6 x n Jacobian [linear; angular] in world-aligned axes at the frame's origin."""
        jacobian = self._frame_jacobians.get(frame_id)
        if jacobian is None:
            jacobian = self._frame_jacobians[frame_id] = pin.getFrameJacobian(
                self.model, self.data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
        return jacobian

    def frame_velocity(self, frame_id: int) -> np.ndarray:
        """[linear; angular] velocity of the frame's origin in world-aligned axes."""
        velocity = self._frame_velocities.get(frame_id)
        if velocity is None:
            velocity = self._frame_velocities[frame_id] = pin.getFrameVelocity(
                self.model, self.data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            ).vector
        return velocity

    def frame_drift(self, frame_id: int) -> np.ndarray:
        """J̇ v of the frame: classical [linear; angular] acceleration at zero joint acceleration."""
        drift = self._frame_drifts.get(frame_id)
        if drift is None:
            drift = self._frame_drifts[frame_id] = pin.getFrameClassicalAcceleration(
                self.model, self.data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            ).vector
        return drift
