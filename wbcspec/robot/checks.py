"""What a MuJoCo model may hold that the controller cannot represent, listed all at once."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from wbcspec.robot.model import RobotError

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


def check_representable(m: mujoco.MjModel, path: Path) -> None:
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
