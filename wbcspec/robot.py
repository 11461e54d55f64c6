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

import os
import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
import pinocchio as pin

from wbcspec.errors import WbcError

BaseType = Literal["fixed", "floating"]
BASE_TYPES: tuple[BaseType, ...] = ("fixed", "floating")

ROBOTS_DIR = Path(__file__).resolve().parent.parent / "robots"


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

    # --- state map -------------------------------------------------------------------------

    def from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Convert a MuJoCo state to Pinocchio's (q, v)."""
        q = np.array(qpos, dtype=float) - self.q_offset
        v = np.array(qvel, dtype=float)
        if self.floating:
            quat_wxyz = qpos[3:7]
            q[3:7] = (quat_wxyz[1], quat_wxyz[2], quat_wxyz[3], quat_wxyz[0])
            rotation = _rotation_from_wxyz(quat_wxyz)
            v[0:3] = rotation.T @ qvel[0:3]
        return q, v

    def to_mujoco(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Convert Pinocchio's (q, v) to MuJoCo's (qpos, qvel)."""
        qpos = np.array(q, dtype=float) + self.q_offset
        qvel = np.array(v, dtype=float)
        if self.floating:
            quat_wxyz = np.array((q[6], q[3], q[4], q[5]))
            qpos[3:7] = quat_wxyz
            qvel[0:3] = _rotation_from_wxyz(quat_wxyz) @ v[0:3]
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


def bundled_robots() -> dict[str, Path]:
    """Bundled robot names and the MJCF file each loads (its scene when there is one)."""
    robots = {}
    if ROBOTS_DIR.is_dir():
        for folder in sorted(ROBOTS_DIR.iterdir()):
            scene = folder / "scene.xml"
            model = folder / f"{folder.name}.xml"
            if scene.is_file():
                robots[folder.name] = scene
            elif model.is_file():
                robots[folder.name] = model
    return robots


def resolve_robot_path(robot: str | Path, relative_to: Path | None = None) -> tuple[str, Path]:
    """Find the MJCF file of a bundled robot name or a path.

    Args:
        robot: bundled name (see `bundled_robots`) or a path to an MJCF file.
        relative_to: folder a relative path is resolved against (the behavior file's folder).

    Returns:
        The robot's display name and the file to load.
    """
    robots = bundled_robots()
    text = str(robot)
    if text in robots:
        return text, robots[text]
    path = Path(text).expanduser()
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    if path.is_file():
        return path.stem, path
    if path.suffix.lower() in (".xml", ".urdf") or "/" in text or "\\" in text:
        raise RobotError(f"robot file not found: {path}")
    from wbcspec.errors import unknown_name_message

    raise RobotError(unknown_name_message("robot", text, robots))


def load_robot(
    robot: str | Path,
    base: BaseType = "fixed",
    obstacles: Sequence[ObstacleGeometry] = (),
    relative_to: Path | None = None,
) -> Robot:
    """Load a robot by bundled name or MJCF path.

    Args:
        robot: bundled name or path to an MJCF file.
        base: "floating" keeps the free joint; "fixed" removes it, welding the root body where
            the model places it, and turns off the floor's collisions (a welded robot standing on
            a floor would push on it with forces no controller models).
        obstacles: static shapes to add to the world.
        relative_to: folder a relative robot path is resolved against.

    Raises:
        RobotError: missing or unreadable file, or an element Pinocchio cannot represent.
    """
    if base not in BASE_TYPES:
        raise RobotError(f"unknown base '{base}' (valid: fixed, floating)")
    name, path = resolve_robot_path(robot, relative_to)
    spec = _read_spec(path)
    free_joints = [joint for joint in spec.joints if joint.type == mujoco.mjtJoint.mjJNT_FREE]
    if len(free_joints) > 1:
        raise RobotError(f"{path}: {len(free_joints)} free joints; wbcspec controls one robot")
    if base == "fixed":
        _weld_root(spec, free_joints)
    elif not free_joints:
        raise RobotError(f"{path}: base 'floating' needs a free joint on the root body")
    for obstacle in obstacles:
        _add_obstacle(spec, obstacle)
    try:
        mj_model = spec.compile()
    except Exception as error:  # MuJoCo raises ValueError with its own message
        raise RobotError(f"{path}: MuJoCo cannot compile the model: {_first_line(error)}") from None
    _check_representable(mj_model, path)
    return _build_robot(name, path, base, mj_model, list(obstacles))


def _first_line(error: Exception) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def _read_spec(path: Path) -> mujoco.MjSpec:
    """MuJoCo's specification of an MJCF or URDF file (a URDF is completed by `_complete_urdf`)."""
    if not path.is_file():
        raise RobotError(f"robot file not found: {path}")
    try:
        root_tag = ElementTree.parse(path).getroot().tag
    except ElementTree.ParseError as error:
        raise RobotError(f"{path}: not an XML file: {error}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise RobotError(f"{path}: cannot read: {error}") from None
    is_urdf = root_tag == "robot"
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as error:
        kind = "URDF" if is_urdf else "MJCF"
        raise RobotError(f"{path}: not a valid {kind} model: {_first_line(error)}") from None
    if is_urdf:
        _complete_urdf(spec, path)
    return spec


URDF_FREE_JOINT = "floating_base"
# Mesh file formats MuJoCo decodes.
MESH_FORMATS = (".stl", ".obj", ".msh")
URDF_FLOOR = "floor"
URDF_INTEGRATOR = mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def _complete_urdf(spec: mujoco.MjSpec, path: Path) -> None:
    """Turn MuJoCo's reading of a URDF into a model wbcspec can simulate, in both bases.

    A URDF describes links, joints and their limits, and nothing of a scene. Added here:

    * mesh files named ``package://PKG/…`` are found in an ancestor folder of the URDF named
      PKG (or holding a PKG folder), or under ``$ROS_PACKAGE_PATH``;
    * links joined by fixed joints stay bodies of their own (``fusestatic`` off), so their
      names (hands, soles, cameras) are frames a behavior can use;
    * a torque motor on every revolute, continuous and prismatic joint, its ``ctrlrange`` the
      joint's URDF ``effort`` limit (unbounded where the URDF gives none);
    * a free joint ``floating_base`` on the root link (removed again for a fixed base), the
      root lifted so that the lowest collision geometry touches z = 0 at the zero
      configuration, and a floor plane ``floor`` there;
    * a link's mass and inertia from its ``<inertial>`` alone (MuJoCo would otherwise give a
      link without one the mass of its geometry);
    * the joints of a massless link without geometry and with one child (a "virtual" link that
      splits a two- or three-axis joint into revolute ones) moved to that child, since MuJoCo
      moves no body without mass (the virtual link's name is then no frame);
    * collision geometry that collides with the floor and obstacles but not with itself
      (a URDF does not say which links may touch, and neighbouring links' meshes often
      overlap);
    * MuJoCo's ``implicitfast`` integrator at its default 2 ms step.
    """
    spec.compiler.fusestatic = False
    # URDF: a link's mass and inertia are its <inertial> (none: zero), never its geometry's.
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.integrator = URDF_INTEGRATOR
    _resolve_package_meshes(spec, path)
    _merge_massless_links(spec)
    for mesh in spec.meshes:
        # Nothing reads a mesh's inertia then; as a shell, a flat or open mesh compiles too.
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    for geom in spec.geoms:
        geom.contype = 1
        geom.conaffinity = 0
    one_dof = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
    for joint in spec.joints:
        if joint.type not in one_dof:
            continue
        motor = spec.add_actuator()
        motor.name = joint.name
        motor.target = joint.name
        motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
        effort = float(np.max(np.abs(joint.actfrcrange)))
        if joint.actfrclimited != mujoco.mjtLimited.mjLIMITED_FALSE and effort > 0:
            motor.ctrlrange = [-effort, effort]
            motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    roots = list(spec.worldbody.bodies)
    if not roots:
        raise RobotError(f"{path}: the URDF has no link")
    if len(roots) != 1:
        raise RobotError(f"{path}: {len(roots)} root links; wbcspec controls one robot")
    root = roots[0]
    if not any(joint.type == mujoco.mjtJoint.mjJNT_FREE for joint in root.joints):
        root.add_freejoint(name=URDF_FREE_JOINT)
    massless = _massless_moving_links(spec)
    if massless:
        raise RobotError(
            f"{path}: links that move but weigh nothing: {', '.join(massless)} (MuJoCo needs "
            "mass on every moving body: give each an <inertial>, or put the joints of a chain of "
            "massless links on the one link that carries the mass)"
        )
    try:
        model = spec.compile()
    except Exception as error:
        raise RobotError(
            f"{path}: MuJoCo cannot compile the model: {_first_line(error)} (a URDF takes "
            "MuJoCo's compiler options, such as balanceinertia, in a <mujoco><compiler …/>"
            "</mujoco> element of its <robot>)"
        ) from None
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    lowest = min(
        (
            data.geom_xpos[geom][2]
            + data.geom_xmat[geom].reshape(3, 3)[2] @ model.geom_aabb[geom, :3]
            - np.abs(data.geom_xmat[geom].reshape(3, 3)[2]) @ model.geom_aabb[geom, 3:]
            for geom in range(model.ngeom)
        ),
        default=0.0,
    )
    root.pos = [root.pos[0], root.pos[1], root.pos[2] - lowest]
    floor = spec.worldbody.add_geom()
    floor.name = URDF_FLOOR
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [0.0, 0.0, 0.05]
    floor.rgba = [0.8, 0.8, 0.8, 1.0]
    floor.contype = 1
    floor.conaffinity = 1


# What a joint carries besides its name, placement and axis (all a URDF can set and more).
_JOINT_ATTRIBUTES = (
    "type",
    "ref",
    "stiffness",
    "springref",
    "limited",
    "range",
    "margin",
    "solref_limit",
    "solimp_limit",
    "actfrclimited",
    "actfrcrange",
    "armature",
    "damping",
    "frictionloss",
    "solref_friction",
    "solimp_friction",
    "group",
)


def _welded_mass(body: mujoco.MjsBody) -> float:
    """A body's mass with that of the bodies fixed to it (no joint between) [kg]."""
    return body.mass + sum(_welded_mass(child) for child in body.bodies if not child.joints)


def _joint_copy(joint: mujoco.MjsJoint, rotation: np.ndarray, offset: np.ndarray) -> dict:
    """A joint's attributes, its anchor and axis re-expressed in a frame at ``offset`` rotated by
    ``rotation`` (both in the joint's body frame): p' = Rᵀ (p − o), a' = Rᵀ a."""
    attributes = {name: getattr(joint, name) for name in _JOINT_ATTRIBUTES}
    attributes = {
        name: value.copy() if isinstance(value, np.ndarray) else value
        for name, value in attributes.items()
    }
    attributes["name"] = joint.name
    attributes["pos"] = rotation.T @ (np.asarray(joint.pos, float) - offset)
    attributes["axis"] = rotation.T @ np.asarray(joint.axis, float)
    return attributes


def _merge_massless_links(spec: mujoco.MjSpec) -> None:
    """Move the joints of every massless, geometry-free link with one child onto that child.

    MuJoCo applies a body's joints in order, each about its anchor and axis in the body's frame
    as the joints before it have turned it: the parent's joints, re-expressed in the child's
    frame (`_joint_copy` with the child's placement) and put before the child's own, move the
    child as the chain did. The emptied link becomes a frame, so the child keeps its placement.
    Links are taken parents first, so a chain of virtual links collapses onto its last child.
    """
    for body in list(spec.bodies):
        children = list(body.bodies)
        if (
            body.name == "world"
            or not body.joints
            or len(children) != 1
            or body.geoms
            or body.sites
            or _welded_mass(body) > 0.0
        ):
            continue
        child = children[0]
        rotation = _rotation_from_wxyz(np.asarray(child.quat, float))
        offset = np.asarray(child.pos, float)
        joints = [_joint_copy(joint, rotation, offset) for joint in body.joints]
        joints += [_joint_copy(joint, np.eye(3), np.zeros(3)) for joint in child.joints]
        for joint in [*body.joints, *child.joints]:
            spec.delete(joint)
        for attributes in joints:
            joint = child.add_joint()
            for name, value in attributes.items():
                setattr(joint, name, value)
        body.to_frame()


def _massless_moving_links(spec: mujoco.MjSpec) -> list[str]:
    """Links with a joint whose mass, with the links fixed to them, is zero, and that
    `_merge_massless_links` could not fold into a child (several children, or geometry)."""

    return [
        f"'{body.name}'"
        for body in spec.bodies
        if body.joints and body.name != "world" and _welded_mass(body) <= 0.0
    ]


def _resolve_package_meshes(spec: mujoco.MjSpec, path: Path) -> None:
    """Replace ``package://PKG/rest`` mesh URIs by the files they name; list the missing."""
    search = [*path.resolve().parents]
    search += [
        Path(folder) for folder in os.environ.get("ROS_PACKAGE_PATH", "").split(":") if folder
    ]
    missing = []
    for mesh in spec.meshes:
        uri = mesh.file
        if uri.startswith("file://"):
            mesh.file = uri[len("file://") :]
            continue
        if not uri.startswith("package://"):
            continue
        package, _, rest = uri[len("package://") :].partition("/")
        candidates = [
            candidate
            for folder in search
            for candidate in (
                (folder / rest) if folder.name == package else None,
                folder / package / rest,
            )
            if candidate is not None
        ]
        found = next((candidate for candidate in candidates if candidate.is_file()), None)
        if found is None:
            missing.append(uri)
        else:
            mesh.file = str(found)
    if missing:
        raise RobotError(
            f"{path}: mesh files not found: {', '.join(missing)} (looked for each package "
            "among the URDF's ancestor folders and in $ROS_PACKAGE_PATH)"
        )
    unreadable = [
        mesh.file for mesh in spec.meshes if Path(mesh.file).suffix.lower() not in MESH_FORMATS
    ]
    if unreadable:
        raise RobotError(
            f"{path}: meshes MuJoCo cannot read: {', '.join(unreadable)} (convert them to STL or "
            "OBJ and point the URDF at the copies)"
        )


def _weld_root(spec: mujoco.MjSpec, free_joints: list) -> None:
    for joint in free_joints:
        _keep_parent_contact_filter(spec, joint.parent)
        spec.delete(joint)
    for key in spec.keys:
        # A keyframe written for the floating robot carries the free joint's 7 + 6 numbers.
        qpos = list(key.qpos)
        if free_joints and len(qpos) > 0:
            key.qpos = qpos[7:]
        qvel = list(key.qvel)
        if free_joints and len(qvel) > 0:
            key.qvel = qvel[6:]
    for geom in spec.geoms:
        if geom.type == mujoco.mjtGeom.mjGEOM_PLANE:
            geom.contype = 0
            geom.conaffinity = 0


def _keep_parent_contact_filter(spec: mujoco.MjSpec, root: mujoco.MjsBody) -> None:
    """Keep the contacts the floating model filters out when its root is welded to the world.

    MuJoCo skips contacts between a body and its parent (``filterparent``), counting bodies
    joined without a joint as one; but never for bodies welded to the world. A welded root
    would then collide with its own thighs or spine wherever the model lets their geoms
    overlap (dm_control's CMU humanoid does by 5 cm), pushing on the robot with forces the
    controller knows nothing of. Excluding those pairs keeps the floating model's contacts.
    """
    if spec.option.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT:
        return
    welded, jointed, pending = [], [], [root]
    while pending:
        body = pending.pop()
        welded.append(body)
        for child in body.bodies:
            (jointed if child.joints else pending).append(child)
    for body in welded:
        for child in jointed:
            if body.name and child.name:
                exclude = spec.add_exclude()
                exclude.bodyname1 = body.name
                exclude.bodyname2 = child.name


_SHAPES = {
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
}


def _add_obstacle(spec: mujoco.MjSpec, obstacle: ObstacleGeometry) -> None:
    geom = spec.worldbody.add_geom()
    geom.name = obstacle.name
    geom.type = _SHAPES[obstacle.shape]
    size = list(obstacle.size) + [0.0] * (3 - len(obstacle.size))
    geom.size = size
    geom.pos = list(obstacle.position)
    geom.quat = list(obstacle.orientation)
    geom.rgba = list(obstacle.rgba)
    geom.contype = 1
    geom.conaffinity = 1


_ONE_DOF_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


class _Problems:
    """Unsupported elements of a model, grouped by what is wrong and what to do about it."""

    def __init__(self, m: mujoco.MjModel) -> None:
        self.model = m
        self.groups: dict[tuple[str, str], list[str]] = {}

    def add(
        self, kind: mujoco.mjtObj, index: int, what: str, remedy: str, unnamed: str = ""
    ) -> None:
        """One element: its name, or ``unnamed`` (else its index) when it has none."""
        name = mujoco.mj_id2name(self.model, kind, index)
        label = f"'{name}'" if name else (unnamed or f"#{index}")
        self.groups.setdefault((what, remedy), []).append(label)

    def message(self) -> str:
        """All the groups in one line: ``what: 'a', 'b' (remedy); …``."""
        parts = [
            f"{what}: {', '.join(names)} ({remedy})"
            for (what, remedy), names in self.groups.items()
        ]
        return "; ".join(parts)


def _equality_description(m: mujoco.MjModel, equality: int) -> str:
    """An unnamed equality constraint told by what it ties (a URDF <mimic> has no name)."""
    kind = mujoco.mjtEq(int(m.eq_type[equality]))
    # Connect and weld constraints name their object type (body or site); the others do not.
    object_type = int(m.eq_objtype[equality])
    object_kind = (
        mujoco.mjtObj(object_type)
        if object_type
        else {
            mujoco.mjtEq.mjEQ_JOINT: mujoco.mjtObj.mjOBJ_JOINT,
            mujoco.mjtEq.mjEQ_TENDON: mujoco.mjtObj.mjOBJ_TENDON,
        }.get(kind, mujoco.mjtObj.mjOBJ_BODY)
    )
    names = [
        mujoco.mj_id2name(m, object_kind, int(m.eq_obj1id[equality])),
        mujoco.mj_id2name(m, object_kind, int(m.eq_obj2id[equality])),
    ]
    tied = " and ".join(f"'{name}'" for name in names if name)
    return f"{kind.name.removeprefix('mjEQ_').lower()} #{equality} ({tied})"


def _check_representable(m: mujoco.MjModel, path: Path) -> None:
    """Refuse MuJoCo features whose forces the controller's model of the dynamics would lack.

    Pinocchio's rigid-body model plus `Robot.passive_force` (linear joint springs and dampers)
    is what the controller knows; anything else MuJoCo would apply (dry friction, tendon and
    equality forces, gravity compensation, fluid forces, actuators other than torque motors) is
    refused, every element at once, each named with what to change.
    """
    problems = _Problems(m)
    joint, tendon, body = (
        mujoco.mjtObj.mjOBJ_JOINT,
        mujoco.mjtObj.mjOBJ_TENDON,
        mujoco.mjtObj.mjOBJ_BODY,
    )
    free = mujoco.mjtJoint.mjJNT_FREE
    for joint_id in range(m.njnt):
        joint_type = int(m.jnt_type[joint_id])
        if joint_type == mujoco.mjtJoint.mjJNT_BALL:
            problems.add(joint, joint_id, "ball joints", "replace each by three hinges")
        body_id = m.jnt_bodyid[joint_id]
        if joint_type == free and body_id != 0 and m.body_parentid[body_id] != 0:
            problems.add(
                joint, joint_id, "free joints below the root", "only a child of the worldbody"
            )
        if joint_type == free and m.jnt_stiffness[joint_id] != 0:
            problems.add(joint, joint_id, "springs on a free joint", "remove its stiffness")
        if np.any(m.jnt_stiffnesspoly[joint_id] != 0) or m.jnt_springyield[joint_id] != 0:
            problems.add(
                joint,
                joint_id,
                "nonlinear or yielding joint springs",
                "keep a linear stiffness: remove stiffnesspoly and springyield",
            )
    frictional = {int(m.dof_jntid[dof]) for dof in range(m.nv) if m.dof_frictionloss[dof] != 0}
    for joint_id in sorted(frictional):
        problems.add(
            joint,
            joint_id,
            "joint frictionloss (dry friction, a constraint MuJoCo solves)",
            "remove frictionloss or set it to 0",
        )
    nonlinear_damping = {
        int(m.dof_jntid[dof]) for dof in range(m.nv) if np.any(m.dof_dampingpoly[dof] != 0)
    }
    for joint_id in sorted(nonlinear_damping):
        problems.add(
            joint, joint_id, "nonlinear joint damping", "keep a linear damping: remove dampingpoly"
        )
    tendon_actuators = {
        int(m.actuator_trnid[actuator, 0])
        for actuator in range(m.nu)
        if m.actuator_trntype[actuator] == mujoco.mjtTrn.mjTRN_TENDON
    }
    for tendon_id in range(m.ntendon):
        acting = (
            m.tendon_limited[tendon_id]
            or m.tendon_stiffness[tendon_id] != 0
            or np.any(m.tendon_stiffnesspoly[tendon_id] != 0)
            or m.tendon_damping[tendon_id] != 0
            or np.any(m.tendon_dampingpoly[tendon_id] != 0)
            or m.tendon_frictionloss[tendon_id] != 0
            or m.tendon_armature[tendon_id] != 0
            or tendon_id in tendon_actuators
        )
        if acting:
            problems.add(
                tendon,
                tendon_id,
                "tendons that exert force (range, stiffness, damping, frictionloss, armature or "
                "an actuator)",
                "remove those attributes, or the tendon",
            )
    for equality in range(m.neq):
        problems.add(
            mujoco.mjtObj.mjOBJ_EQUALITY,
            equality,
            "equality constraints (closed loops and couplings)",
            "remove them",
            unnamed=_equality_description(m, equality),
        )
    for flex in range(m.nflex):
        problems.add(mujoco.mjtObj.mjOBJ_FLEX, flex, "flex (deformable) elements", "remove them")
    for body_id in np.flatnonzero(m.body_gravcomp != 0):
        problems.add(body, int(body_id), "bodies with gravcomp", "set gravcomp to 0")
    if m.opt.density != 0 or m.opt.viscosity != 0:
        problems.groups[("fluid forces", "set both to 0")] = ["<option> density, viscosity"]
    for actuator in range(m.nu):
        is_motor = (
            m.actuator_trntype[actuator] == mujoco.mjtTrn.mjTRN_JOINT
            and m.actuator_dyntype[actuator] == mujoco.mjtDyn.mjDYN_NONE
            and m.actuator_gaintype[actuator] == mujoco.mjtGain.mjGAIN_FIXED
            and m.actuator_biastype[actuator] == mujoco.mjtBias.mjBIAS_NONE
        )
        kind = mujoco.mjtObj.mjOBJ_ACTUATOR
        if not is_motor:
            problems.add(
                kind,
                actuator,
                "actuators that are not joint torque motors",
                "use <motor joint=…>: the controller commands torques",
            )
        elif int(m.jnt_type[m.actuator_trnid[actuator, 0]]) not in _ONE_DOF_JOINTS:
            problems.add(
                kind, actuator, "motors on a joint that is not a hinge or slide", "remove them"
            )
    if problems.groups:
        raise RobotError(f"{path}: unsupported by the dynamics model: {problems.message()}")


def _rotation_from_wxyz(quat_wxyz: np.ndarray) -> np.ndarray:
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, np.asarray(quat_wxyz, dtype=float))
    return matrix.reshape(3, 3)


def _se3(quat_wxyz: np.ndarray, position: np.ndarray) -> pin.SE3:
    return pin.SE3(_rotation_from_wxyz(quat_wxyz), np.array(position, dtype=float))


def _build_robot(
    name: str, path: Path, base: BaseType, m: mujoco.MjModel, obstacles: list[ObstacleGeometry]
) -> Robot:
    model = pin.Model()
    model.name = name
    model.gravity = pin.Motion(np.array(m.opt.gravity), np.zeros(3))
    # For every MuJoCo body: the Pinocchio joint it moves with and its placement in that joint.
    body_joint = {0: 0}
    body_in_joint = {0: pin.SE3.Identity()}
    body_frame = {0: 0}
    q_offset = []
    joints: list[JointInfo] = []
    pending_joints = []
    for body in range(1, m.nbody):
        parent = int(m.body_parentid[body])
        joint_id = body_joint[parent]
        placement = body_in_joint[parent] * _se3(m.body_quat[body], m.body_pos[body])
        for mj_joint in range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body]):
            joint_name = (
                mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, mj_joint) or f"joint{mj_joint}"
            )
            joint_type = int(m.jnt_type[mj_joint])
            if joint_type == mujoco.mjtJoint.mjJNT_FREE:
                # MuJoCo's free joint carries the body's world pose itself (body pos is only qpos0).
                joint_id = model.addJoint(
                    joint_id, pin.JointModelFreeFlyer(), pin.SE3.Identity(), joint_name
                )
                q_offset.extend([0.0] * 7)
                placement = pin.SE3.Identity()
                continue
            axis = np.array(m.jnt_axis[mj_joint], dtype=float)
            anchor = np.array(m.jnt_pos[mj_joint], dtype=float)
            if joint_type == mujoco.mjtJoint.mjJNT_HINGE:
                joint_model = pin.JointModelRevoluteUnaligned(axis)
                # MuJoCo rotates the body about the anchor: joint frame at the anchor, body behind it.
                joint_placement = placement * pin.SE3(np.eye(3), anchor)
                placement = pin.SE3(np.eye(3), -anchor)
                kind = "hinge"
            else:
                joint_model = pin.JointModelPrismaticUnaligned(axis)
                joint_placement = placement
                placement = pin.SE3.Identity()
                kind = "slide"
            limited = bool(m.jnt_limited[mj_joint])
            lower, upper = m.jnt_range[mj_joint] if limited else (-np.inf, np.inf)
            offset = float(m.qpos0[m.jnt_qposadr[mj_joint]])
            joint_id = model.addJoint(
                joint_id,
                joint_model,
                joint_placement,
                joint_name,
                np.array([1e6]),
                np.array([1e6]),
                np.array([lower - offset if limited else -1e6]),
                np.array([upper - offset if limited else 1e6]),
            )
            q_offset.append(offset)
            pending_joints.append(
                (joint_name, kind, joint_id, lower - offset, upper - offset, mj_joint)
            )
        inertia = _body_inertia(m, body)
        model.appendBodyToJoint(joint_id, inertia, placement)
        body_name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body) or f"body{body}"
        frame = model.addBodyFrame(body_name, joint_id, placement, body_frame[parent])
        body_joint[body] = joint_id
        body_in_joint[body] = placement
        body_frame[body] = frame

    site_names = []
    for site in range(m.nsite):
        site_name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, site) or f"site{site}"
        body = int(m.site_bodyid[site])
        placement = body_in_joint[body] * _se3(m.site_quat[site], m.site_pos[site])
        model.addFrame(
            pin.Frame(
                site_name, body_joint[body], body_frame[body], placement, pin.FrameType.OP_FRAME
            )
        )
        site_names.append(site_name)

    model.armature = np.array(m.dof_armature, dtype=float)
    torque_limits = np.zeros(m.nv)
    actuated = np.zeros(m.nv, dtype=bool)
    actuator_dof = np.zeros(m.nu, dtype=int)
    actuator_gear = np.ones(m.nu)
    for actuator in range(m.nu):
        mj_joint = m.actuator_trnid[actuator, 0]
        dof = int(m.jnt_dofadr[mj_joint])
        gear = float(m.actuator_gear[actuator, 0])
        ctrl_limit = (
            np.max(np.abs(m.actuator_ctrlrange[actuator]))
            if m.actuator_ctrllimited[actuator]
            else np.inf
        )
        force_limit = (
            np.max(np.abs(m.actuator_forcerange[actuator]))
            if m.actuator_forcelimited[actuator]
            else np.inf
        )
        torque_limits[dof] += min(abs(gear) * ctrl_limit, force_limit)
        actuated[dof] = True
        actuator_dof[actuator] = dof
        actuator_gear[actuator] = gear
    for mj_joint in range(m.njnt):
        # A joint's actuatorfrcrange clamps the sum of its actuators' forces (URDF's effort).
        if m.jnt_actfrclimited[mj_joint] and m.jnt_type[mj_joint] != mujoco.mjtJoint.mjJNT_FREE:
            dof = int(m.jnt_dofadr[mj_joint])
            limit = float(np.max(np.abs(m.jnt_actfrcrange[mj_joint])))
            torque_limits[dof] = min(torque_limits[dof], limit)

    for joint_name, kind, joint_id, lower, upper, _ in pending_joints:
        joints.append(
            JointInfo(
                name=joint_name,
                kind=kind,
                q_index=model.joints[joint_id].idx_q,
                v_index=model.joints[joint_id].idx_v,
                lower=float(lower),
                upper=float(upper),
                torque_limit=float(torque_limits[model.joints[joint_id].idx_v]),
                armature=float(m.dof_armature[model.joints[joint_id].idx_v]),
            )
        )
    springs_on = not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_SPRING
    dampers_on = not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_DAMPER
    # Pending joints and `joints` are in the same order: pair each JointInfo with its MuJoCo id.
    sprung = [
        (joint, pending[-1])
        for joint, pending in zip(joints, pending_joints, strict=True)
        if springs_on and m.jnt_stiffness[pending[-1]] != 0
    ]
    spring_reference = [
        m.qpos_spring[m.jnt_qposadr[mj_joint]] - m.qpos0[m.jnt_qposadr[mj_joint]]
        for _, mj_joint in sprung
    ]
    keyframe_names = [
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_KEY, key) or f"key{key}" for key in range(m.nkey)
    ]
    body_names = [
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body) or f"body{body}"
        for body in range(1, m.nbody)
    ]
    return Robot(
        name=name,
        path=path,
        base=base,
        mj_model=m,
        model=model,
        joints=joints,
        torque_limits=torque_limits,
        actuated=actuated,
        joint_damping=np.array(m.dof_damping if dampers_on else np.zeros(m.nv), dtype=float),
        actuator_dof=actuator_dof,
        actuator_gear=actuator_gear,
        q_offset=np.array(q_offset),
        site_names=site_names,
        body_names=body_names,
        keyframe_names=keyframe_names,
        obstacles=obstacles,
        spring_v_indices=np.array([joint.v_index for joint, _ in sprung], dtype=int),
        spring_q_indices=np.array([joint.q_index for joint, _ in sprung], dtype=int),
        spring_stiffness=np.array([m.jnt_stiffness[mj_joint] for _, mj_joint in sprung]),
        spring_reference=np.array(spring_reference, dtype=float),
    )


def _body_inertia(m: mujoco.MjModel, body: int) -> pin.Inertia:
    """Spatial inertia of a MuJoCo body expressed in the body frame."""
    rotation = _rotation_from_wxyz(m.body_iquat[body])
    rotational = rotation @ np.diag(m.body_inertia[body]) @ rotation.T
    return pin.Inertia(float(m.body_mass[body]), np.array(m.body_ipos[body]), rotational)
