"""The Pinocchio model of a compiled MuJoCo model, body by body (see `wbcspec.robot`)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from wbcspec.robot.model import (
    BaseType,
    JointInfo,
    ObstacleGeometry,
    Robot,
    rotation_from_wxyz,
    se3,
)


def build_robot(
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
        placement = body_in_joint[parent] * se3(m.body_quat[body], m.body_pos[body])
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
        placement = body_in_joint[body] * se3(m.site_quat[site], m.site_pos[site])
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
    rotation = rotation_from_wxyz(m.body_iquat[body])
    rotational = rotation @ np.diag(m.body_inertia[body]) @ rotation.T
    return pin.Inertia(float(m.body_mass[body]), np.array(m.body_ipos[body]), rotational)
