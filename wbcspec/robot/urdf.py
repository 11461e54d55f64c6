"""A URDF completed for MuJoCo: a free joint, a floor, actuators, meshes found, massless links folded."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from wbcspec.robot.model import RobotError, first_line, rotation_from_wxyz

URDF_FREE_JOINT = "floating_base"
# Mesh file formats MuJoCo decodes.
MESH_FORMATS = (".stl", ".obj", ".msh")
URDF_FLOOR = "floor"
URDF_INTEGRATOR = mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def complete_urdf(spec: mujoco.MjSpec, path: Path) -> None:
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
            f"{path}: MuJoCo cannot compile the model: {first_line(error)} (a URDF takes "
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
        rotation = rotation_from_wxyz(np.asarray(child.quat, float))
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
