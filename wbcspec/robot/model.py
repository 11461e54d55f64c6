"""Robot model layer: one MJCF file, a MuJoCo model and a Pinocchio model that are the same robot.

The Pinocchio model is built from the *compiled* MuJoCo model rather than by a second parser
reading the XML. MuJoCo has already resolved everything that changes the dynamics (inertias
computed from geoms, defaults classes, `ref` offsets, armature), so walking `mjModel` body by body
gives a Pinocchio model whose mass matrix, bias forces and Jacobians equal MuJoCo's to round-off,
keeps one Pinocchio joint per MuJoCo joint (several hinges in one body stay separate, named as in
the MJCF) and one frame per site and body.

State convention used everywhere in wbcspec is Pinocchio's:

* free joint: ``q[0:3]`` position [m], ``q[3:7]`` quaternion **x, y, z, w**; ``v[0:3]`` linear and
  ``v[3:6]`` angular velocity, both in the **base** frame.
* MuJoCo stores ``qpos[3:7]`` as **w, x, y, z**, ``qvel[0:3]`` in the **world** frame and
  ``qvel[3:6]`` in the body frame, so ``qvel = T v`` with ``T = blkdiag(R, I)``.
* hinge and slide joints: ``q = qpos − qpos0`` (MuJoCo's ``ref``), ``v = qvel``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
import pinocchio as pin

from wbcspec.errors import WbcError

BaseType = Literal["fixed", "floating"]
BASE_TYPES: tuple[BaseType, ...] = ("fixed", "floating")

# The bundled robots: a checkout's robots/, or the copy a wheel installs inside the package.
_CHECKOUT_ROBOTS = Path(__file__).resolve().parents[2] / "robots"
ROBOTS_DIR = (
    _CHECKOUT_ROBOTS
    if _CHECKOUT_ROBOTS.is_dir()
    else Path(__file__).resolve().parents[1] / "robots"
)


class RobotError(WbcError):
    """A robot that cannot be found, parsed or represented faithfully."""


@dataclass(frozen=True)
class JointInfo:
    """One MuJoCo joint with a single degree of freedom (hinge or slide).

    Attributes:
        name: MuJoCo joint name.
        kind: "hinge" [rad] or "slide" [m].
        q_index: index in Pinocchio's configuration vector.
        v_index: index in Pinocchio's velocity vector (equal to MuJoCo's dof index).
        lower: lower position limit, or -inf.
        upper: upper position limit, or +inf.
        torque_limit: largest actuator torque [N m or N], 0 when the joint is not actuated.
        armature: reflected rotor inertia [kg m²].
    """

    name: str
    kind: str
    q_index: int
    v_index: int
    lower: float
    upper: float
    torque_limit: float
    armature: float


@dataclass(frozen=True)
class ObstacleGeometry:
    """A static shape added to the world: it collides, is drawn and can be measured against.

    Attributes:
        name: geom name in the MuJoCo model.
        shape: "sphere", "box" or "capsule".
        position: centre in the world [m].
        size: sphere [radius]; box [hx, hy, hz] half sizes; capsule [radius, half_length] [m].
        orientation: quaternion w, x, y, z.
        rgba: colour.
    """

    name: str
    shape: str
    # Tuples of any length to a checker: the file's schema checks the lengths (3, 4, 4).
    position: tuple[float, ...]
    size: tuple[float, ...]
    orientation: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)
    rgba: tuple[float, ...] = (0.9, 0.3, 0.2, 0.5)


@dataclass
class Robot:
    """A robot loaded from MJCF as a MuJoCo model and an identical Pinocchio model.

    Attributes:
        name: bundled name or the file's stem.
        path: the MJCF file that was loaded.
        base: "fixed" (root welded to the world) or "floating" (free joint).
        mj_model: compiled MuJoCo model (the simulator's).
        model: Pinocchio model with one joint per MuJoCo joint and a frame per site and body.
        joints: the one-DOF joints in DOF order.
        torque_limits: per velocity coordinate, the largest actuator torque; 0 where unactuated.
        actuated: boolean mask over velocity coordinates.
        joint_damping: MuJoCo's passive joint damping per velocity coordinate [N m s/rad] (0 where
            the damper is off: `<option><flag damper="disable"/>`).
        spring_v_indices: velocity coordinates of the one-DOF joints with a spring.
        spring_q_indices: their configuration coordinates.
        spring_stiffness: their stiffness [N m/rad or N/m] (none when springs are disabled).
        spring_reference: their rest positions (MuJoCo's ``springref``) in Pinocchio coordinates
            (``springref − qpos0``) [rad or m].
        obstacles: static shapes added to the world.
    """

    name: str
    path: Path
    base: BaseType
    mj_model: mujoco.MjModel
    model: pin.Model
    joints: list[JointInfo]
    torque_limits: np.ndarray
    actuated: np.ndarray
    joint_damping: np.ndarray
    actuator_dof: np.ndarray
    actuator_gear: np.ndarray
    q_offset: np.ndarray
    site_names: list[str]
    body_names: list[str]
    keyframe_names: list[str]
    obstacles: list[ObstacleGeometry] = field(default_factory=list)
    spring_v_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    spring_q_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    spring_stiffness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    spring_reference: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def floating(self) -> bool:
        return self.base == "floating"

    @property
    def static_geoms(self) -> np.ndarray:
        """Per MuJoCo geom, whether it is fixed to the world (floor, obstacles, a welded base)."""
        model = self.mj_model
        return model.body_weldid[model.geom_bodyid] == 0

    @property
    def joint_names(self) -> list[str]:
        return [joint.name for joint in self.joints]

    @property
    def frame_names(self) -> list[str]:
        """Names a behavior can use as an operational frame: sites first, then bodies."""
        return self.site_names + [name for name in self.body_names if name not in self.site_names]

    @property
    def root_body(self) -> str:
        return self.body_names[0]

    def joint(self, name: str) -> JointInfo:
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise KeyError(name)

    def frame_id(self, name: str) -> int:
        """Pinocchio frame id of a site (preferred) or body."""
        for frame_type in (pin.FrameType.OP_FRAME, pin.FrameType.BODY):
            if self.model.existFrame(name, frame_type):
                return self.model.getFrameId(name, frame_type)
        raise KeyError(name)

    def mj_body_id(self, name: str) -> int:
        return mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, name)

    def frame_point(self, data: mujoco.MjData, frame: str, point) -> tuple[int, np.ndarray]:
        """The MuJoCo body carrying a frame (a site, else a body), and the world position [m] of
        a point given in the frame, from MuJoCo data after its kinematics."""
        offset = np.asarray(point, dtype=float)
        site = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_SITE, frame)
        if site >= 0:
            rotation = data.site_xmat[site].reshape(3, 3)
            return int(self.mj_model.site_bodyid[site]), data.site_xpos[site] + rotation @ offset
        body = self.mj_body_id(frame)
        return body, data.xpos[body] + data.xmat[body].reshape(3, 3) @ offset

    # --- state map -------------------------------------------------------------------------

    def from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Convert a MuJoCo state to Pinocchio's (q, v)."""
        q = np.array(qpos, dtype=float) - self.q_offset
        v = np.array(qvel, dtype=float)
        if self.floating:
            quat_wxyz = qpos[3:7]
            q[3:7] = (quat_wxyz[1], quat_wxyz[2], quat_wxyz[3], quat_wxyz[0])
            rotation = rotation_from_wxyz(quat_wxyz)
            v[0:3] = rotation.T @ qvel[0:3]
        return q, v

    def to_mujoco(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Convert Pinocchio's (q, v) to MuJoCo's (qpos, qvel)."""
        qpos = np.array(q, dtype=float) + self.q_offset
        qvel = np.array(v, dtype=float)
        if self.floating:
            quat_wxyz = np.array((q[6], q[3], q[4], q[5]))
            qpos[3:7] = quat_wxyz
            qvel[0:3] = rotation_from_wxyz(quat_wxyz) @ v[0:3]
        return qpos, qvel

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        """T with ``qvel = T v``: identity except the free joint's linear block, R."""
        transform = np.eye(self.nv)
        if self.floating:
            transform[0:3, 0:3] = pin.Quaternion(np.asarray(q[3:7])).matrix()
        return transform

    def keyframe(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio (q, v) of a MuJoCo keyframe."""
        key_id = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_KEY, name)
        if key_id < 0:
            raise KeyError(name)
        return self.from_mujoco(self.mj_model.key_qpos[key_id], self.mj_model.key_qvel[key_id])

    def neutral(self) -> tuple[np.ndarray, np.ndarray]:
        """The model's default configuration (MuJoCo's qpos0) at rest."""
        return self.from_mujoco(self.mj_model.qpos0, np.zeros(self.nv))

    @property
    def has_passive_forces(self) -> bool:
        """Whether MuJoCo applies joint springs or dampers to this robot."""
        return bool(self.spring_stiffness.size or np.any(self.joint_damping))

    def passive_force(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """MuJoCo's passive joint force ``qfrc_passive`` as a Pinocchio generalized force.

        Per one-DOF joint with stiffness k, rest position q_s and damping d (MuJoCo's linear
        spring and damper):

            τ_passive,i = −k_i (q_i − q_s,i) − d_i v_i      [N m or N]

        A free joint's damping d acts on MuJoCo's velocity ``qvel = T v`` (world-frame linear
        velocity): τ = −Tᵀ (d I) T v = −d v, as MuJoCo gives all six of its DOFs one damping
        and R is orthogonal.
        The controller's bias is ``b + g − τ_passive``: the torque it commands cancels the
        springs and dampers as it cancels gravity.

        Args:
            q: configuration (Pinocchio convention).
            v: generalized velocity.

        Returns:
            The generalized passive force (size nv).
        """
        force = -self.joint_damping * v
        if self.spring_stiffness.size:
            force[self.spring_v_indices] -= self.spring_stiffness * (
                q[self.spring_q_indices] - self.spring_reference
            )
        return force

    def torque_to_ctrl(self, tau: np.ndarray) -> np.ndarray:
        """Actuator controls that produce the generalized torque ``tau`` on actuated DOFs."""
        return tau[self.actuator_dof] / self.actuator_gear

    def joint_limit_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper limits per one-DOF joint in DOF order (Pinocchio coordinates)."""
        lower = np.array([joint.lower for joint in self.joints])
        upper = np.array([joint.upper for joint in self.joints])
        return lower, upper


def rotation_from_wxyz(quat_wxyz: np.ndarray) -> np.ndarray:
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, np.asarray(quat_wxyz, dtype=float))
    return matrix.reshape(3, 3)


def se3(quat_wxyz: np.ndarray, position: np.ndarray) -> pin.SE3:
    return pin.SE3(rotation_from_wxyz(quat_wxyz), np.array(position, dtype=float))


def first_line(error: Exception) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__
