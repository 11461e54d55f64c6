"""The state's per-state frame quantities and the tasks' per-state caches: what they hand out is
what Pinocchio gives at that state, however the states follow one another."""

import gc
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from wbcspec.state import RobotState, model_description
from wbcspec.tasks import JointLimitTask, PointTask

GAINS: dict[str, Any] = {"stiffness": 100.0, "damping": 20.0}
WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def pinocchio_reference(model, q, v):
    """Pinocchio's own data after the state's calls (`RobotState.update`), from Python."""
    data = model.createData()
    pin.crba(model, data, q)
    pin.nonLinearEffects(model, data, q, v)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data)
    pin.updateFramePlacements(model, data)
    return data


@pytest.mark.parametrize("core", ["compiled", "numpy"])
@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_frame_quantities_are_pinocchios_at_each_update(helpers, core, base):
    """Every frame's quantities are Pinocchio's from Python exactly (the compiled robot state
    runs the same algorithms), tracked frames or not; and the Jacobians and mass matrix handed
    out at one state keep their values after the next update."""
    robot = helpers.robot("humanoid", base)
    state = RobotState(robot, core=core)
    assert state.compiled_state == (core == "compiled")
    hand = robot.frame_id("right_hand")
    rng = np.random.default_rng(3)
    kept = None
    for step in range(3):
        q, v = helpers.near_keyframe(robot, rng, spread=0.3, speed=1.0)
        state.update(q, v)
        if kept is not None:
            before, values = kept
            for array, value in zip(before, values, strict=True):
                np.testing.assert_array_equal(array, value)
        model, data = robot.model, pinocchio_reference(robot.model, q, v)
        np.testing.assert_array_equal(state.mass_matrix, pin.crba(model, data, q))
        # The hand from the first state on; every frame at the last.
        frames = range(model.nframes) if step == 2 else [hand]
        for frame in frames:
            # Read twice: the second read is the kept one.
            for _ in range(2):
                np.testing.assert_array_equal(
                    state.frame_jacobian(frame),
                    pin.getFrameJacobian(model, data, frame, WORLD_ALIGNED),
                )
                np.testing.assert_array_equal(
                    state.frame_velocity(frame),
                    pin.getFrameVelocity(model, data, frame, WORLD_ALIGNED).vector,
                )
                np.testing.assert_array_equal(
                    state.frame_drift(frame),
                    pin.getFrameClassicalAcceleration(model, data, frame, WORLD_ALIGNED).vector,
                )
                np.testing.assert_array_equal(state.frame_rotation(frame), data.oMf[frame].rotation)
                np.testing.assert_array_equal(
                    state.frame_translation(frame), data.oMf[frame].translation
                )
                placement = state.frame_placement(frame)
                np.testing.assert_array_equal(placement.rotation, data.oMf[frame].rotation)
        # (Pinocchio's Python placements are live views of its data: kept by the compiled state
        # only.)
        handed = (state.frame_jacobian(hand), state.mass_matrix)
        if state.compiled_state:
            handed += (state.frame_translation(hand), state.frame_rotation(hand))
        kept = (handed, [array.copy() for array in handed])


def test_a_model_with_other_joints_is_updated_from_python(helpers):
    """A joint the compiled state does not rebuild (a ball joint) leaves the state on
    Pinocchio's Python calls, saying why."""
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(joint, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(ValueError, match="'ball' is a JointModelSpherical"):
        model_description(model)


def test_task_caches_tell_a_new_state_from_a_freed_one(helpers):
    """A state made after another was freed may take its id and its count of updates: the
    tasks' per-state caches must not take the one for the other."""
    robot = helpers.robot("humanoid")
    q_indices, v_indices = helpers.joint_indices(robot)
    lower = np.array([joint.lower for joint in robot.joints])
    upper = np.array([joint.upper for joint in robot.joints])
    point = PointTask("point", robot.frame_id("left_hand"), np.array([0.03, -0.02, 0.05]), **GAINS)
    limits = JointLimitTask("limits", q_indices, v_indices, lower, upper, 0.5, robot.nv, **GAINS)
    rng = np.random.default_rng(5)
    revisions = set()
    for _ in range(4):
        q, v = helpers.near_keyframe(robot, rng, spread=0.5, speed=1.0)
        state = RobotState(robot)
        state.update(q, v)
        revisions.add(state.revision)
        fresh_point = PointTask(
            "point", robot.frame_id("left_hand"), np.array([0.03, -0.02, 0.05]), **GAINS
        )
        fresh_limits = JointLimitTask(
            "limits", q_indices, v_indices, lower, upper, 0.5, robot.nv, **GAINS
        )
        reference = np.zeros(3)
        np.testing.assert_array_equal(
            point.compute_error(state, reference), fresh_point.compute_error(state, reference)
        )
        np.testing.assert_array_equal(
            point.compute_jacobian(state), fresh_point.compute_jacobian(state)
        )
        np.testing.assert_array_equal(
            limits.compute_error(state, None), fresh_limits.compute_error(state, None)
        )
        np.testing.assert_array_equal(
            limits.compute_row_activation(state), fresh_limits.compute_row_activation(state)
        )
        del state
        gc.collect()
    assert len(revisions) == 4
