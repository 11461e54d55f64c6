"""The robot's dynamic state at one control tick, computed once and shared by every task."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin

from wbcspec import core as cores
from wbcspec.core import DEFAULT_CORE, CoreName, kernels
from wbcspec.robot import Robot

_REVISIONS = itertools.count(1)

# The joint types the compiled robot state rebuilds, by Pinocchio's short name (the codes of
# src/core/model_state.hpp's `JointType`).
COMPILED_JOINTS = {
    "JointModelFreeFlyer": 0,
    "JointModelRX": 1,
    "JointModelRY": 2,
    "JointModelRZ": 3,
    "JointModelRevoluteUnaligned": 4,
    "JointModelPX": 5,
    "JointModelPY": 6,
    "JointModelPZ": 7,
    "JointModelPrismaticUnaligned": 8,
}
_UNALIGNED = {"JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"}


def _placement_rows(placements) -> np.ndarray:
    """[R row-major | p] per placement (k x 12)."""
    rows = np.zeros((len(placements), 12))
    for index, placement in enumerate(placements):
        rows[index, :9] = placement.rotation.reshape(9)
        rows[index, 9:] = placement.translation
    return rows


def model_description(model: pin.Model):
    """The Pinocchio model as the compiled robot state rebuilds it (`wbcspec._core.
    ModelDescription`): joints, bodies' inertias, armature, gravity and frames, as arrays.

    Raises:
        ValueError: a joint of a type the compiled state does not rebuild (`COMPILED_JOINTS`),
            or the compiled core without it.
    """
    compiled = cores.compiled
    if compiled is None or not hasattr(compiled, "ModelDescription"):
        raise ValueError("the compiled core is built without the compiled robot state")
    joints = range(1, model.njoints)
    types = []
    axes = np.zeros((len(joints), 3))
    for row, index in enumerate(joints):
        joint = model.joints[index]
        kind = joint.shortname()
        if kind not in COMPILED_JOINTS:
            raise ValueError(f"joint '{model.names[index]}' is a {kind}")
        types.append(COMPILED_JOINTS[kind])
        if kind in _UNALIGNED:
            axes[row] = joint.extract().axis
    inertias = np.zeros((model.njoints, 13))
    for index, inertia in enumerate(model.inertias):
        inertias[index, 0] = inertia.mass
        inertias[index, 1:4] = inertia.lever
        inertias[index, 4:] = inertia.inertia.reshape(9)
    frames = [model.frames[index] for index in range(1, model.nframes)]
    description = compiled.ModelDescription()
    description.nq, description.nv = model.nq, model.nv
    description.joint_names = [str(model.names[index]) for index in joints]
    description.joint_types = types
    description.parents = [int(model.parents[index]) for index in joints]
    description.q_indices = [int(model.idx_qs[index]) for index in joints]
    description.v_indices = [int(model.idx_vs[index]) for index in joints]
    description.joint_placements = _placement_rows([model.jointPlacements[i] for i in joints])
    description.axes = axes
    description.inertias = inertias
    description.armature = np.asarray(model.armature, dtype=float)
    description.gravity = np.asarray(model.gravity.vector, dtype=float)
    description.frame_names = [str(frame.name) for frame in frames]
    description.frame_joints = [int(frame.parentJoint) for frame in frames]
    description.frame_parents = [int(frame.parentFrame) for frame in frames]
    description.frame_types = [int(frame.type) for frame in frames]
    description.frame_placements = _placement_rows([frame.placement for frame in frames])
    return description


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

    **Compiled.** In the compiled core, for a model whose joints are all of `COMPILED_JOINTS`
    (``compiled_state`` says whether it is), the same calls run in C++ in one call
    (`wbcspec._core.ModelState`, src/core/model_state.cpp: Pinocchio's algorithms compiled from
    its headers over the model rebuilt from this one, equal to these calls to rounding), the
    whitening and the frames' quantities with them: a frame read at one state is tracked, and
    from the next update on its Jacobian, velocity, drift and placement come in the same call
    (all frames of a tick in one pass). ``data``, Pinocchio's Python data, is then not updated.
    Each update's arrays are its own, as Pinocchio's Python calls return them: an array handed
    out at one state keeps its values after the next update.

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
        # The compiled robot state (`wbcspec._core.ModelState`), None: Pinocchio from Python
        # (the numpy core, or a joint it does not rebuild: `compiled_state_error` says which).
        self._compiled = None
        self.compiled_state_error = ""
        if core == "compiled":
            try:
                self._compiled = cores.compiled.ModelState(  # type: ignore[union-attr]
                    model_description(robot.model),
                    self._com_moving_fraction,
                    np.asarray(self._com_fixed_part, dtype=float).reshape(3),
                )
            except ValueError as error:
                self.compiled_state_error = str(error)
        # Per tracked frame id its slot in the compiled state's frame arrays, and those arrays
        # at this state (Jacobians, velocities, drifts, rotations, translations).
        self._slots: dict[int, int] = {}
        self._frames: tuple[np.ndarray, ...] = ()
        # Per frame id, what was read of it at this state (Pinocchio from Python; emptied by
        # `update`).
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
        self.q = q
        self.v = v
        if self._compiled is not None:
            positive, packed = self._compiled.update(q, v)
            if not positive:
                raise ValueError("the mass matrix is not positive definite at this state")
            self._unpack(packed)
            if self._passive:
                self.bias = self.bias - self.robot.passive_force(q, v)
            self._inverse_mass_matrix = None
            return
        # What was read of the frames at the last state (the compiled state's are in its arrays).
        self._frame_jacobians.clear()
        self._frame_velocities.clear()
        self._frame_drifts.clear()
        self._frame_rotations.clear()
        self._frame_translations.clear()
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

    def _unpack(self, packed: np.ndarray) -> None:
        """The compiled state's quantities as views of the one vector its update returns (the
        layout of src/core/model_state.hpp: row-major matrices, then the tracked frames)."""
        nv = self.nv
        square = nv * nv
        self.mass_matrix = packed[:square].reshape(nv, nv)
        self.whitening = packed[square : 2 * square].reshape(nv, nv)
        self.mass_whitening = packed[2 * square : 3 * square].reshape(nv, nv)
        start = 3 * square
        self.bias = packed[start : start + nv]
        start += nv
        self.com = packed[start : start + 3]
        self.com_velocity = packed[start + 3 : start + 6]
        self.com_drift = packed[start + 6 : start + 9]
        start += 9
        self.com_jacobian = packed[start : start + 3 * nv].reshape(3, nv)
        self._unpack_frames(packed[start + 3 * nv :])

    def _unpack_frames(self, packed: np.ndarray) -> None:
        """The tracked frames' quantities, per slot: Jacobians (6 x nv), velocities, drifts,
        rotations (3 x 3) and positions."""
        nv, count = self.nv, len(self._slots)
        start = 6 * nv * count
        self._frames = (
            packed[:start].reshape(count, 6, nv),
            packed[start : start + 6 * count].reshape(count, 6),
            packed[start + 6 * count : start + 12 * count].reshape(count, 6),
            packed[start + 12 * count : start + 21 * count].reshape(count, 3, 3),
            packed[start + 21 * count : start + 24 * count].reshape(count, 3),
        )

    @property
    def inverse_mass_matrix(self) -> np.ndarray:
        """A⁻¹ [1/kg, 1/(kg m²)] at the state."""
        if self._inverse_mass_matrix is None:
            self._inverse_mass_matrix = self.whitening @ self.whitening.T
        return self._inverse_mass_matrix

    # --- frame quantities (valid after update) -----------------------------------------------

    @property
    def compiled_state(self) -> bool:
        """Whether `update` runs in the compiled core (`wbcspec._core.ModelState`)."""
        return self._compiled is not None

    def _slot(self, frame_id: int) -> int:
        """The frame's slot in the compiled state's frame arrays; a frame read for the first
        time is tracked from here on, and the arrays are remade at this state with it."""
        slot = self._slots.get(frame_id)
        if slot is None:
            assert self._compiled is not None
            slot = self._slots[frame_id] = self._compiled.track(frame_id)
            self._unpack_frames(self._compiled.frames())
        return slot

    def frame_placement(self, frame_id: int) -> pin.SE3:
        """The frame's placement in world (Pinocchio's, read live: prefer `frame_rotation` and
        `frame_translation`, kept per state)."""
        if self._compiled is not None:
            return pin.SE3(self.frame_rotation(frame_id), self.frame_translation(frame_id))
        return self.data.oMf[frame_id]

    def frame_rotation(self, frame_id: int) -> np.ndarray:
        """3 x 3 rotation of the frame's axes in world."""
        if self._compiled is not None:
            slot = self._slot(frame_id)
            return self._frames[3][slot]
        rotation = self._frame_rotations.get(frame_id)
        if rotation is None:
            rotation = self._frame_rotations[frame_id] = self.data.oMf[frame_id].rotation
        return rotation

    def frame_translation(self, frame_id: int) -> np.ndarray:
        """Position of the frame's origin in world [m]."""
        if self._compiled is not None:
            slot = self._slot(frame_id)  # first: tracking a frame remakes the arrays
            return self._frames[4][slot]
        translation = self._frame_translations.get(frame_id)
        if translation is None:
            translation = self._frame_translations[frame_id] = self.data.oMf[frame_id].translation
        return translation

    def frame_jacobian(self, frame_id: int) -> np.ndarray:
        """6 x n Jacobian [linear; angular] in world-aligned axes at the frame's origin."""
        if self._compiled is not None:
            slot = self._slot(frame_id)
            return self._frames[0][slot]
        jacobian = self._frame_jacobians.get(frame_id)
        if jacobian is None:
            jacobian = self._frame_jacobians[frame_id] = pin.getFrameJacobian(
                self.model, self.data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
        return jacobian

    def frame_velocity(self, frame_id: int) -> np.ndarray:
        """[linear; angular] velocity of the frame's origin in world-aligned axes."""
        if self._compiled is not None:
            slot = self._slot(frame_id)  # first: tracking a frame remakes the arrays
            return self._frames[1][slot]
        velocity = self._frame_velocities.get(frame_id)
        if velocity is None:
            velocity = self._frame_velocities[frame_id] = pin.getFrameVelocity(
                self.model, self.data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            ).vector
        return velocity

    def frame_drift(self, frame_id: int) -> np.ndarray:
        """J̇ v of the frame: classical [linear; angular] acceleration at zero joint acceleration."""
        if self._compiled is not None:
            slot = self._slot(frame_id)  # first: tracking a frame remakes the arrays
            return self._frames[2][slot]
        drift = self._frame_drifts.get(frame_id)
        if drift is None:
            drift = self._frame_drifts[frame_id] = pin.getFrameClassicalAcceleration(
                self.model, self.data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            ).vector
        return drift
