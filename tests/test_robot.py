"""The Pinocchio model built from the compiled MuJoCo model is the same robot.

States are sampled in MuJoCo's coordinates (qpos uniform in every joint range, random base pose
and velocities) and mapped with `Robot.from_mujoco`, so the state map is part of every check.
With T = `Robot.velocity_map(q)` (qvel = T v):

* mass matrix: A = Tᵀ M_mj T;
* bias: h = Tᵀ (qfrc_bias − qfrc_passive + M_mj c), c = q̈_mj − T v̇ = [R (ω × v_lin); 0] the
  acceleration the change of axes adds on a floating base, qfrc_passive MuJoCo's joint springs
  and dampers;
* Jacobians: J = J_mj T;
* forward dynamics: qacc = T v̇ + c.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from wbcspec.errors import WbcError
from wbcspec.robot import RobotError, bundled_robots, load_robot
from wbcspec.simulator import Simulator
from wbcspec.state import RobotState

PARITY_TOLERANCE = 1e-9
STATES = 24

CONFIGURATIONS = [
    ("humanoid", "fixed"),
    ("humanoid", "floating"),
    ("tree", "floating"),
    ("springs", "fixed"),
    ("springs", "floating"),
    ("biped", "fixed"),
    ("biped", "floating"),
]
TEST_MODELS = {"tree": "tree.xml", "springs": "springs.xml", "biped": "biped.urdf"}


@pytest.fixture(params=CONFIGURATIONS, ids=["-".join(c) for c in CONFIGURATIONS], scope="module")
def robot(request, helpers):
    name, base = request.param
    model = helpers.TREE_MODEL.parent / TEST_MODELS[name] if name in TEST_MODELS else name
    return helpers.robot(model, base)


def mujoco_states(robot, seed: int, count: int = STATES):
    """Yield (d, q, v, T) for random MuJoCo states, with mj_forward done and q, v mapped."""
    m = robot.mj_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)
    for _ in range(count):
        mujoco.mj_resetData(m, d)
        qpos = m.qpos0.copy()
        for joint in range(m.njnt):
            address = m.jnt_qposadr[joint]
            if m.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE:
                qpos[address : address + 3] = rng.uniform(-1.0, 1.0, 3)
                quaternion = rng.normal(size=4)
                qpos[address + 3 : address + 7] = quaternion / np.linalg.norm(quaternion)
            else:
                lower, upper = m.jnt_range[joint]
                qpos[address] = rng.uniform(lower, upper)
        d.qpos[:] = qpos
        d.qvel[:] = 1.5 * rng.normal(size=m.nv)
        mujoco.mj_forward(m, d)
        q, v = robot.from_mujoco(d.qpos, d.qvel)
        yield d, q, v, robot.velocity_map(q)


def full_mass_matrix(m, d) -> np.ndarray:
    matrix = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, matrix)
    return matrix


def frame_change_acceleration(robot, v: np.ndarray, T: np.ndarray) -> np.ndarray:
    """c = q̈_mj − T v̇: the free joint's world linear velocity R v_lin changes as R rotates."""
    c = np.zeros(robot.nv)
    if robot.floating:
        c[0:3] = T[0:3, 0:3] @ np.cross(v[3:6], v[0:3])
    return c


def updated_state(robot, q, v) -> RobotState:
    state = RobotState(robot)
    state.update(q, v)
    return state


# --- model parity --------------------------------------------------------------------------


def test_mass_matrix_matches_mujoco(robot, helpers):
    state = RobotState(robot)
    for d, q, v, T in mujoco_states(robot, seed=1):
        state.update(q, v)
        expected = T.T @ full_mass_matrix(robot.mj_model, d) @ T
        helpers.assert_relative(state.mass_matrix, expected, PARITY_TOLERANCE, what="A")
        identity = state.inverse_mass_matrix @ state.mass_matrix
        helpers.assert_relative(identity, np.eye(robot.nv), 1e-9, what="A⁻¹ A")
        whitened = state.whitening @ state.whitening.T
        helpers.assert_relative(whitened, state.inverse_mass_matrix, 1e-12, what="W Wᵀ")


def test_bias_forces_match_mujoco(robot, helpers):
    state = RobotState(robot)
    for d, q, v, T in mujoco_states(robot, seed=2):
        state.update(q, v)
        c = frame_change_acceleration(robot, v, T)
        expected = T.T @ (d.qfrc_bias - d.qfrc_passive + full_mass_matrix(robot.mj_model, d) @ c)
        helpers.assert_relative(state.bias, expected, PARITY_TOLERANCE, what="bias")


def test_passive_force_matches_mujoco(robot, helpers):
    """Springs (stiffness, springref, ref offsets) and dampers, free joint's included: the
    controller's τ_passive is Tᵀ qfrc_passive."""
    largest = 0.0
    for d, q, v, T in mujoco_states(robot, seed=11):
        passive = robot.passive_force(q, v)
        helpers.assert_relative(passive, T.T @ d.qfrc_passive, PARITY_TOLERANCE, what="passive")
        largest = max(largest, float(np.abs(d.qfrc_passive).max()))
    assert robot.has_passive_forces == (largest > 0.0)


def test_springs_model_has_every_passive_element(helpers):
    """The parity tests above see springs on hinges and a slide, a springref, a ref offset,
    joint and free-joint damping, and a tendon that exerts no force."""
    robot = helpers.robot(helpers.TREE_MODEL.parent / "springs.xml", "floating")
    m = robot.mj_model
    assert robot.spring_stiffness.size == 4
    assert np.count_nonzero(robot.spring_reference) == 3
    assert np.any(m.qpos0 != 0.0)
    assert np.all(robot.joint_damping[0:6] > 0.0)
    assert m.ntendon == 1
    assert robot.joint("extend").kind == "slide"


def test_site_and_body_placements_match_mujoco(robot, helpers):
    m = robot.mj_model
    state = RobotState(robot)
    for d, q, v, _ in mujoco_states(robot, seed=3):
        state.update(q, v)
        for site in robot.site_names:
            placement = state.frame_placement(robot.frame_id(site))
            site_id = m.site(site).id
            helpers.assert_relative(
                placement.translation, d.site_xpos[site_id], PARITY_TOLERANCE, 1.0, site
            )
            rotation = d.site_xmat[site_id].reshape(3, 3)
            helpers.assert_relative(placement.rotation, rotation, PARITY_TOLERANCE, 1.0, site)
        for body in robot.body_names:
            placement = state.frame_placement(robot.model.getFrameId(body, pin.FrameType.BODY))
            body_id = m.body(body).id
            helpers.assert_relative(
                placement.translation, d.xpos[body_id], PARITY_TOLERANCE, 1.0, body
            )
            rotation = d.xmat[body_id].reshape(3, 3)
            helpers.assert_relative(placement.rotation, rotation, PARITY_TOLERANCE, 1.0, body)


def test_site_and_body_jacobians_match_mujoco(robot, helpers):
    m = robot.mj_model
    state = RobotState(robot)
    linear, angular = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    frames = [(site, pin.FrameType.OP_FRAME) for site in robot.site_names]
    frames += [(body, pin.FrameType.BODY) for body in robot.body_names]
    for d, q, v, T in mujoco_states(robot, seed=4):
        state.update(q, v)
        ours, theirs = [], []
        for name, kind in frames:
            if kind == pin.FrameType.OP_FRAME:
                mujoco.mj_jacSite(m, d, linear, angular, m.site(name).id)
            else:
                mujoco.mj_jacBody(m, d, linear, angular, m.body(name).id)
            ours.append(state.frame_jacobian(robot.model.getFrameId(name, kind)))
            theirs.append(np.vstack([linear, angular]) @ T)
        scale = np.linalg.norm(np.vstack(theirs))
        for (name, _), jacobian, expected in zip(frames, ours, theirs, strict=True):
            helpers.assert_relative(jacobian, expected, PARITY_TOLERANCE, scale, name)


def test_centre_of_mass_matches_mujoco(robot, helpers):
    m = robot.mj_model
    state = RobotState(robot)
    linear = np.zeros((3, m.nv))
    for d, q, v, T in mujoco_states(robot, seed=5):
        state.update(q, v)
        helpers.assert_relative(state.com, d.subtree_com[0], PARITY_TOLERANCE, 1.0, "com")
        mujoco.mj_jacSubtreeCom(m, d, linear, 0)
        helpers.assert_relative(
            state.com_jacobian, linear @ T, PARITY_TOLERANCE, 1.0, "com jacobian"
        )
        helpers.assert_relative(
            state.com_velocity, linear @ d.qvel, PARITY_TOLERANCE, 1.0, "com velocity"
        )


def test_forward_dynamics_matches_mujoco(robot, helpers):
    m = robot.mj_model
    saved_flags = m.opt.disableflags
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    rng = np.random.default_rng(6)
    data = robot.model.createData()
    try:
        for d, q, v, T in mujoco_states(robot, seed=7):
            tau = 10.0 * rng.normal(size=robot.nv)
            if robot.floating:
                tau[0:6] = 0.0
            d.qfrc_applied[:] = tau
            mujoco.mj_forward(m, d)
            assert d.nefc == 0, "joint limits active: the sample left a joint range"
            acceleration = pin.aba(robot.model, data, q, v, tau + robot.passive_force(q, v))
            expected = T @ acceleration + frame_change_acceleration(robot, v, T)
            helpers.assert_relative(d.qacc, expected, PARITY_TOLERANCE, what="qacc")
    finally:
        m.opt.disableflags = saved_flags


# --- state map -----------------------------------------------------------------------------


def test_state_map_round_trip(robot, helpers):
    rng = np.random.default_rng(8)
    for _ in range(STATES):
        q, v = helpers.random_state(robot, rng)
        qpos, qvel = robot.to_mujoco(q, v)
        q_back, v_back = robot.from_mujoco(qpos, qvel)
        np.testing.assert_allclose(q_back, q, rtol=0, atol=1e-14)
        np.testing.assert_allclose(v_back, v, rtol=0, atol=1e-13)
        assert robot.velocity_map(q) @ v == pytest.approx(qvel, abs=1e-13)
    for d, q, v, _ in mujoco_states(robot, seed=9, count=8):
        qpos, qvel = robot.to_mujoco(q, v)
        np.testing.assert_allclose(qpos, d.qpos, rtol=0, atol=1e-14)
        np.testing.assert_allclose(qvel, d.qvel, rtol=0, atol=1e-13)


def test_floating_base_velocity_convention(humanoid_floating):
    """v[0:3] is the base's linear velocity in the base frame, v[3:6] its angular velocity."""
    robot = humanoid_floating
    m = robot.mj_model
    for d, q, v, _ in mujoco_states(robot, seed=10, count=5):
        body = robot.mj_body_id(robot.root_body)
        local = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, local, 1)
        np.testing.assert_allclose(v[3:6], local[0:3], atol=1e-12)
        np.testing.assert_allclose(v[0:3], local[3:6], atol=1e-12)
        rotation = d.xmat[body].reshape(3, 3)
        np.testing.assert_allclose(pin.Quaternion(q[3:7]).matrix(), rotation, atol=1e-12)


def test_keyframe_in_both_bases(humanoid_fixed, humanoid_floating):
    q_floating, v_floating = humanoid_floating.keyframe("stand")
    q_fixed, v_fixed = humanoid_fixed.keyframe("stand")
    assert q_floating[3:7] == pytest.approx([0.0, 0.0, 0.0, 1.0])
    assert q_floating[0:3] == pytest.approx([0.0, 0.0, 0.9459534])
    np.testing.assert_array_equal(q_floating[7:], q_fixed)
    assert not v_floating.any() and not v_fixed.any()
    assert humanoid_fixed.joint_names == humanoid_floating.joint_names
    assert len(humanoid_fixed.joints) == 29


def test_ref_offset_and_limits_of_the_tree(tree_floating):
    """MuJoCo's `ref` is Pinocchio's zero; the limits move with it."""
    robot = tree_floating
    joint = robot.joint("arm_b")
    assert robot.q_offset[joint.q_index] == pytest.approx(0.3)
    assert (joint.lower, joint.upper) == pytest.approx((-1.5 - 0.3, 1.2 - 0.3))
    q, _ = robot.neutral()
    assert q[joint.q_index] == pytest.approx(0.0)
    assert robot.joint("slide").kind == "slide"
    assert robot.joint("slide").armature == pytest.approx(0.3)
    assert not robot.actuated[robot.joint("slide").v_index]
    assert robot.torque_limits[joint.v_index] == pytest.approx(60.0)  # gear 2 x ctrl 30


# --- bundled robots ------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(bundled_robots()))
def test_bundled_robot_compiles_in_both_bases(name):
    fixed = load_robot(name, "fixed")
    floating = load_robot(name, "floating")
    assert floating.nv == fixed.nv + 6
    assert floating.nq == fixed.nq + 7
    assert floating.joint_names == fixed.joint_names
    for robot in (fixed, floating):
        state = updated_state(robot, *robot.neutral())
        assert np.allclose(state.mass_matrix, state.mass_matrix.T, atol=1e-12)
        assert np.linalg.eigvalsh(state.mass_matrix).min() > 0.0
        mass = sum(inertia.mass for inertia in robot.model.inertias)
        assert mass == pytest.approx(robot.mj_model.body_subtreemass[0], rel=1e-12)


def test_fixed_base_holds_the_keyframe_with_gravity_compensation(humanoid_fixed):
    robot = humanoid_fixed
    simulator = Simulator(robot)
    simulator.reset_keyframe("stand")
    state = RobotState(robot)
    start = simulator.data.site_xpos.copy()
    drift = 0.0
    for _ in range(1000):
        q, v = simulator.state()
        state.update(q, v, simulator.time)
        simulator.step(state.bias)
        drift = max(drift, float(np.linalg.norm(simulator.data.site_xpos - start, axis=1).max()))
    assert simulator.time == pytest.approx(1.0)
    assert drift < 1e-3, f"a site drifted {drift * 1e3:.3f} mm"
    warnings = [int(simulator.data.warning[i].number) for i in range(len(simulator.data.warning))]
    assert not any(warnings), f"MuJoCo warnings {warnings}"


def test_simulator_reports_no_warnings_at_rest(humanoid_fixed):
    simulator = Simulator(humanoid_fixed)
    simulator.reset_keyframe("stand")
    simulator.step(np.zeros(humanoid_fixed.nv))
    assert simulator.warnings() == {}


# --- loading errors ------------------------------------------------------------------------

_HINGES = """
  <worldbody>
    <body name="link">
      <joint name="a" type="hinge" axis="0 0 1" range="-1 1"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.03"/>
      <body name="tip" pos="0 0 0.3">
        <joint name="b" type="hinge" axis="0 1 0" range="-1 1"/>
        <geom type="sphere" size="0.04"/>
      </body>
    </body>
  </worldbody>
"""

BAD_MODELS = {
    "ball": (
        """<mujoco><worldbody><body name="link">
        <joint name="shoulder_ball" type="ball"/>
        <geom type="sphere" size="0.05"/></body></worldbody></mujoco>""",
        "shoulder_ball",
    ),
    "tendon": (
        f"""<mujoco>{_HINGES}<tendon><fixed name="coupling" range="-0.5 0.5">
        <joint joint="a" coef="1"/><joint joint="b" coef="-1"/></fixed></tendon></mujoco>""",
        "coupling",
    ),
    "frictionloss": (
        """<mujoco><worldbody><body name="link">
        <joint name="sticky" type="hinge" axis="0 0 1" frictionloss="0.3"/>
        <geom type="sphere" size="0.05"/></body></worldbody></mujoco>""",
        "sticky",
    ),
    "equality": (
        f"""<mujoco>{_HINGES}<equality><joint name="mimic" joint1="a" joint2="b"/></equality>
        </mujoco>""",
        "mimic",
    ),
}

# Everything wrong at once: the message names every element, grouped by what to do.
_EVERYTHING_WRONG = """<mujoco>
  <option density="1.2"/>
  <worldbody>
    <body name="link">
      <joint name="a" type="hinge" axis="0 0 1" range="-1 1" frictionloss="0.1"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.03"/>
      <body name="tip" pos="0 0 0.3" gravcomp="1">
        <joint name="b" type="hinge" axis="0 1 0" range="-1 1" frictionloss="0.2"/>
        <geom type="sphere" size="0.04"/>
        <body name="ball_link" pos="0 0 0.1">
          <joint name="wrist" type="ball"/>
          <geom type="sphere" size="0.02"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="springy_tendon" stiffness="5"><joint joint="a" coef="1"/></fixed>
    <fixed name="quiet_tendon"><joint joint="b" coef="1"/></fixed>
  </tendon>
  <equality><joint name="mimic" joint1="a" joint2="b"/></equality>
  <actuator>
    <position name="servo" joint="a" kp="10"/>
    <motor name="good" joint="b"/>
  </actuator>
</mujoco>"""


def assert_one_line_robot_error(error: pytest.ExceptionInfo, needle: str) -> None:
    assert isinstance(error.value, RobotError)
    assert isinstance(error.value, WbcError)
    message = str(error.value)
    assert message and "\n" not in message, repr(message)
    assert needle in message, message


def test_missing_file_raises(tmp_path):
    with pytest.raises(RobotError) as error:
        load_robot(tmp_path / "no_such_robot.xml")
    assert_one_line_robot_error(error, "no_such_robot.xml")


def test_non_xml_file_raises(tmp_path):
    path = tmp_path / "garbage.xml"
    path.write_text("this is <not xml at all\n\x01\x02 {]")
    with pytest.raises(RobotError) as error:
        load_robot(path)
    assert_one_line_robot_error(error, "garbage.xml")


@pytest.mark.parametrize("kind", sorted(BAD_MODELS))
def test_unsupported_element_raises(tmp_path, kind):
    text, element = BAD_MODELS[kind]
    path = tmp_path / f"{kind}.xml"
    path.write_text(text)
    with pytest.raises(RobotError) as error:
        load_robot(path, "fixed")
    assert_one_line_robot_error(error, element)


def test_unknown_bundled_name_suggests_the_nearest():
    with pytest.raises(RobotError) as error:
        load_robot("humanoidd")
    assert_one_line_robot_error(error, "'humanoid'")


def test_unknown_base_raises():
    with pytest.raises(RobotError) as error:
        load_robot("humanoid", "wheeled")
    assert_one_line_robot_error(error, "wheeled")


def test_floating_base_needs_a_free_joint(tmp_path):
    path = tmp_path / "arm.xml"
    path.write_text(f"<mujoco>{_HINGES}</mujoco>")
    robot = load_robot(path, "fixed")
    assert robot.joint_names == ["a", "b"]
    with pytest.raises(RobotError) as error:
        load_robot(path, "floating")
    assert_one_line_robot_error(error, "free joint")


def test_every_unsupported_element_is_listed_at_once(tmp_path):
    path = tmp_path / "everything.xml"
    path.write_text(_EVERYTHING_WRONG)
    with pytest.raises(RobotError) as error:
        load_robot(path, "fixed")
    message = str(error.value)
    assert "\n" not in message
    for name, remedy in [
        ("'a', 'b'", "set it to 0"),
        ("'wrist'", "three hinges"),
        ("'springy_tendon'", "or the tendon"),
        ("'mimic'", "remove them"),
        ("'tip'", "gravcomp to 0"),
        ("'servo'", "use <motor joint="),
        ("fluid forces", "density, viscosity"),
    ]:
        assert name in message, (name, message)
        assert remedy in message, (remedy, message)
    for accepted in ("quiet_tendon", "'good'", "'link'"):
        assert accepted not in message, (accepted, message)


def test_springs_dampers_and_force_free_tendons_load(tmp_path):
    """A spring and a damper are passive forces the controller models; a fixed tendon with no
    range, stiffness, damping or actuator exerts none."""
    path = tmp_path / "springy.xml"
    path.write_text(
        f"""<mujoco>{_HINGES.replace('range="-1 1"/>', 'range="-1 1" stiffness="4" damping="2"/>')}
        <tendon><fixed name="quiet"><joint joint="a" coef="1"/><joint joint="b" coef="1"/>
        </fixed></tendon></mujoco>"""
    )
    robot = load_robot(path, "fixed")
    assert list(robot.spring_stiffness) == [4.0, 4.0]
    assert list(robot.joint_damping) == [2.0, 2.0]
    assert robot.mj_model.ntendon == 1


def test_disabled_springs_and_dampers_are_not_modelled(tmp_path):
    path = tmp_path / "disabled.xml"
    hinges = _HINGES.replace('range="-1 1"/>', 'range="-1 1" stiffness="4" damping="2"/>')
    path.write_text(
        f"""<mujoco><option><flag spring="disable" damper="disable"/></option>{hinges}</mujoco>"""
    )
    robot = load_robot(path, "fixed")
    assert not robot.has_passive_forces
    d = mujoco.MjData(robot.mj_model)
    d.qpos[:] = 0.5
    d.qvel[:] = 1.0
    mujoco.mj_forward(robot.mj_model, d)
    assert not d.qfrc_passive.any()


def test_a_joint_actuator_force_range_bounds_the_torque_limit(tmp_path):
    path = tmp_path / "clamped.xml"
    hinges = _HINGES.replace(
        '<joint name="b" type="hinge" axis="0 1 0" range="-1 1"/>',
        '<joint name="b" type="hinge" axis="0 1 0" range="-1 1" actuatorfrcrange="-7 7"/>',
    )
    path.write_text(
        f"""<mujoco>{hinges}<actuator><motor joint="a" gear="2" ctrlrange="-10 10"/>
        <motor joint="b" gear="2" ctrlrange="-10 10"/></actuator></mujoco>"""
    )
    robot = load_robot(path, "fixed")
    assert robot.joint("a").torque_limit == pytest.approx(20.0)
    assert robot.joint("b").torque_limit == pytest.approx(7.0)


_OVERLAPPING_HIPS = """<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05"/>
    <body name="pelvis" pos="0 0 1">
      <freejoint name="root"/>
      <geom name="pelvis_geom" type="box" size="0.1 0.1 0.05"/>
      <body name="hip_mount">
        <geom name="mount_geom" type="sphere" size="0.02" pos="0 0.1 0"/>
        <body name="thigh" pos="0 0.05 0">
          <joint name="hip" type="hinge" axis="0 1 0" range="-1 1"/>
          <geom name="thigh_geom" type="capsule" fromto="0 0 0.02 0 0 -0.4" size="0.05"/>
          <body name="shin" pos="0 0 -0.4">
            <joint name="knee" type="hinge" axis="0 1 0" range="-1 1"/>
            <geom name="shin_geom" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.04"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>"""


def test_a_welded_root_does_not_collide_with_what_the_floating_model_filters(tmp_path):
    """The thigh's geom reaches into the pelvis (its parent through a jointless mount): MuJoCo
    filters that pair on a floating base; welded to the world it would not, unless told."""
    path = tmp_path / "hips.xml"
    path.write_text(_OVERLAPPING_HIPS)
    counts = {}
    for base in ("floating", "fixed"):
        robot = load_robot(path, base)
        d = mujoco.MjData(robot.mj_model)
        mujoco.mj_forward(robot.mj_model, d)
        counts[base] = d.ncon
    assert counts == {"floating": 0, "fixed": 0}
    spec = mujoco.MjSpec.from_string(_OVERLAPPING_HIPS)
    spec.delete(spec.joint("root"))
    model = spec.compile()
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    assert d.ncon > 0, "the model no longer overlaps: the test checks nothing"


# --- URDF ----------------------------------------------------------------------------------

BIPED = Path(__file__).resolve().parent / "models" / "biped.urdf"
URDF_JOINTS = [
    "waist",
    "sensor_slide",
    "left_hip",
    "left_knee",
    "left_ankle",
    "right_hip",
    "right_knee",
    "right_ankle",
]
URDF_EFFORTS = [40, 15, 120, 100, 50, 120, 100, 50]


def lowest_point(model: mujoco.MjModel, data: mujoco.MjData, geoms) -> float:
    """Lowest z of the geoms' bounding boxes [m] (after kinematics)."""
    return min(
        data.geom_xpos[g][2]
        + data.geom_xmat[g].reshape(3, 3)[2] @ model.geom_aabb[g, :3]
        - np.abs(data.geom_xmat[g].reshape(3, 3)[2]) @ model.geom_aabb[g, 3:]
        for g in geoms
    )


@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_urdf_gets_a_motor_per_joint_with_its_effort_limit(base):
    robot = load_robot(BIPED, base)
    assert robot.joint_names == URDF_JOINTS
    assert [joint.torque_limit for joint in robot.joints] == URDF_EFFORTS
    assert robot.actuated[[joint.v_index for joint in robot.joints]].all()
    m = robot.mj_model
    np.testing.assert_array_equal(
        np.abs(m.actuator_ctrlrange), np.array([URDF_EFFORTS, URDF_EFFORTS]).T
    )
    waist = robot.joint("waist")
    assert (waist.lower, waist.upper) == (-np.inf, np.inf)  # continuous
    assert robot.joint("sensor_slide").kind == "slide"
    # Links on fixed joints stay bodies: their names are frames.
    for frame in ("left_sole", "right_sole", "imu_mount"):
        assert frame in robot.frame_names
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_urdf_floating_base_stands_on_an_added_floor():
    robot = load_robot(BIPED, "floating")
    m = robot.mj_model
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.joint(0).name == "floating_base"
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    moving = np.flatnonzero(~robot.static_geoms)
    assert lowest_point(m, d, moving) == pytest.approx(0.0, abs=1e-12)
    floor = m.geom("floor").id
    assert robot.static_geoms[floor] and m.geom_type[floor] == mujoco.mjtGeom.mjGEOM_PLANE
    # Robot geoms collide with the floor, not with each other (the thighs overlap the pelvis).
    collides = (m.geom_contype[:, None] & m.geom_conaffinity[None, :]) | (
        m.geom_conaffinity[:, None] & m.geom_contype[None, :]
    )
    assert collides[np.ix_(moving, [floor])].all()
    assert not collides[np.ix_(moving, moving)].any()
    # Lowered onto the floor by a millimetre, only the soles touch it.
    d.qpos[2] -= 1e-3
    mujoco.mj_forward(m, d)
    touching = {m.body(m.geom_bodyid[c.geom2]).name for c in d.contact[: d.ncon]}
    touching |= {m.body(m.geom_bodyid[c.geom1]).name for c in d.contact[: d.ncon]}
    assert touching == {"world", "left_foot", "right_foot"}


def test_urdf_fixed_base_is_the_floating_one_welded():
    fixed, floating = load_robot(BIPED, "fixed"), load_robot(BIPED, "floating")
    assert fixed.nv == floating.nv - 6
    assert fixed.joint_names == floating.joint_names
    d_fixed, d_floating = mujoco.MjData(fixed.mj_model), mujoco.MjData(floating.mj_model)
    mujoco.mj_forward(fixed.mj_model, d_fixed)
    mujoco.mj_forward(floating.mj_model, d_floating)
    np.testing.assert_allclose(d_fixed.xpos[1:], d_floating.xpos[1:], atol=1e-12)


_CUBE_OBJ = "\n".join(
    [f"v {x} {y} {z}" for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (-0.05, 0.05)]
    + ["f 1 3 4 2", "f 5 6 8 7", "f 1 2 6 5", "f 3 7 8 4", "f 1 5 7 3", "f 2 4 8 6"]
)


def _mesh_urdf(uri: str) -> str:
    return f"""<robot name="meshy">
  <link name="base"><inertial><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><geometry><mesh filename="{uri}"/></geometry></collision></link>
  <link name="arm"><inertial><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.2"/><geometry><mesh filename="{uri}"/></geometry>
    </collision></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="5" velocity="1"/></joint>
</robot>"""


def test_urdf_package_meshes_are_found_beside_the_package(tmp_path):
    package = tmp_path / "meshy_description"
    (package / "urdf").mkdir(parents=True)
    (package / "meshes").mkdir()
    (package / "meshes" / "cube.obj").write_text(_CUBE_OBJ)
    path = package / "urdf" / "meshy.urdf"
    path.write_text(_mesh_urdf("package://meshy_description/meshes/cube.obj"))
    robot = load_robot(path, "floating")
    m = robot.mj_model
    assert np.count_nonzero(m.geom_type == mujoco.mjtGeom.mjGEOM_MESH) == 2
    assert robot.joint_names == ["shoulder"]
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert lowest_point(m, d, np.flatnonzero(~robot.static_geoms)) == pytest.approx(0.0, abs=1e-9)


def test_urdf_missing_package_mesh_is_named(tmp_path):
    path = tmp_path / "meshy.urdf"
    path.write_text(_mesh_urdf("package://nowhere_description/meshes/cube.obj"))
    with pytest.raises(RobotError) as error:
        load_robot(path, "fixed")
    assert_one_line_robot_error(error, "package://nowhere_description/meshes/cube.obj")
    assert "ROS_PACKAGE_PATH" in str(error.value)


def test_urdf_friction_is_refused_with_the_rest(tmp_path):
    path = tmp_path / "sticky.urdf"
    path.write_text(
        BIPED.read_text().replace(
            '<limit lower="0.0" upper="2.2" effort="100" velocity="10"/>',
            '<limit lower="0.0" upper="2.2" effort="100" velocity="10"/>'
            '<dynamics damping="0.5" friction="0.2"/>',
        )
    )
    with pytest.raises(RobotError) as error:
        load_robot(path, "floating")
    assert_one_line_robot_error(error, "'left_knee', 'right_knee' (remove frictionloss")


def test_urdf_mass_is_the_inertials_alone(tmp_path):
    """A link without <inertial> weighs nothing whatever its geometry (URDF's rule; MuJoCo
    would give it the mass of its box)."""
    (tmp_path / "cube.obj").write_text(_CUBE_OBJ)
    text = _mesh_urdf("cube.obj").replace(
        "</robot>",
        """<link name="bumper"><collision><geometry><box size="0.2 0.2 0.2"/></geometry>
    </collision></link>
  <joint name="bumper_joint" type="fixed"><parent link="base"/><child link="bumper"/>
    <origin xyz="0 0 -0.2"/></joint>
</robot>""",
    )
    path = tmp_path / "bumped.urdf"
    path.write_text(text)
    robot = load_robot(path, "floating")
    m = robot.mj_model
    assert m.body("bumper").mass == 0.0
    assert m.body_subtreemass[0] == pytest.approx(2.0)  # base and arm, 1 kg each


def test_urdf_meshes_mujoco_cannot_read_are_listed(tmp_path):
    for name in ("a.dae", "b.DAE"):
        (tmp_path / name).write_text("<COLLADA/>")
    text = _mesh_urdf("a.dae")
    text = text.replace(
        '<origin xyz="0 0 0.2"/><geometry><mesh filename="a.dae"/>',
        '<origin xyz="0 0 0.2"/><geometry><mesh filename="b.DAE"/>',
    )
    path = tmp_path / "collada.urdf"
    path.write_text(text)
    with pytest.raises(RobotError) as error:
        load_robot(path, "fixed")
    assert_one_line_robot_error(error, "a.dae")
    assert "b.DAE" in str(error.value) and "STL or OBJ" in str(error.value)


def test_an_unnamed_equality_is_told_by_what_it_ties(tmp_path):
    """A URDF <mimic> becomes an unnamed joint equality in MuJoCo."""
    path = tmp_path / "mimic.urdf"
    path.write_text(
        BIPED.read_text().replace(
            '<limit lower="0.0" upper="2.2" effort="100" velocity="10"/>\n  </joint>\n  <link name="left_foot">',
            '<limit lower="0.0" upper="2.2" effort="100" velocity="10"/>\n'
            '    <mimic joint="left_hip" multiplier="-1"/>\n  </joint>\n  <link name="left_foot">',
        )
    )
    with pytest.raises(RobotError) as error:
        load_robot(path, "floating")
    assert_one_line_robot_error(error, "joint #0 ('left_knee' and 'left_hip')")


def test_inspect_shows_springs_dampers_and_force_free_tendons():
    from typer.testing import CliRunner

    from wbcspec import cli

    springs = Path(__file__).resolve().parent / "models" / "springs.xml"
    result = CliRunner().invoke(cli.app, ["inspect", str(springs)], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    cells = [
        [cell.strip() for cell in line.strip().strip("│").split("│")]
        for line in result.stdout.splitlines()
        if line.startswith("│")
    ]
    # joint, kind, v index, lower, upper, torque limit, armature, spring, damping
    rows = {row[0]: row[-2:] for row in cells if len(row) == 9}
    assert rows["shoulder"] == ["12", "1.5"]
    assert rows["extend"] == ["200", "4"]
    assert rows["hip"] == ["-", "-"]
    assert "tendons: 1, exerting no force" in result.stdout


_LEFT_HIP = """<joint name="left_hip" type="revolute">
    <origin xyz="0 0.1 -0.06" rpy="0.05 0 0"/>
    <parent link="pelvis"/>
    <child link="left_thigh"/>"""
# The left hip as three revolute joints through two massless "virtual" links.
_VIRTUAL_HIP = """<joint name="left_hip_roll" type="revolute">
    <origin xyz="0 0.1 -0.06" rpy="0.1 0.2 0.3"/><parent link="pelvis"/>
    <child link="left_hip_virtual"/>
    <axis xyz="1 0 0"/><limit lower="-0.5" upper="0.5" effort="80" velocity="10"/>
  </joint>
  <link name="left_hip_virtual"/>
  <joint name="left_hip_yaw" type="revolute">
    <origin xyz="0.01 0.02 0" rpy="0 0 0.4"/><parent link="left_hip_virtual"/>
    <child link="left_hip_virtual_2"/>
    <axis xyz="0 0.3 1"/><limit lower="-0.5" upper="0.5" effort="80" velocity="10"/>
  </joint>
  <link name="left_hip_virtual_2"/>
  <joint name="left_hip" type="revolute">
    <origin xyz="0 0 0.01" rpy="0.05 0 0"/>
    <parent link="left_hip_virtual_2"/>
    <child link="left_thigh"/>"""


def virtual_hip_biped(folder: Path) -> Path:
    text = BIPED.read_text()
    assert _LEFT_HIP in text
    path = folder / "virtual.urdf"
    path.write_text(text.replace(_LEFT_HIP, _VIRTUAL_HIP))
    return path


def test_urdf_virtual_links_fold_into_their_child(tmp_path):
    robot = load_robot(virtual_hip_biped(tmp_path), "floating")
    assert robot.joint_names[-5:] == [
        "left_hip_roll",
        "left_hip_yaw",
        "left_hip",
        "left_knee",
        "left_ankle",
    ]
    m = robot.mj_model
    thigh = m.body("left_thigh").id
    assert list(m.jnt_bodyid[m.body_jntadr[thigh] : m.body_jntadr[thigh] + 3]) == [thigh] * 3
    assert "left_hip_virtual" not in robot.body_names


def test_urdf_massless_moving_links_are_listed(tmp_path):
    """A massless link with a joint and two children cannot be folded into one: MuJoCo moves no
    body without mass, so it is named with what to do."""
    text = (
        virtual_hip_biped(tmp_path)
        .read_text()
        .replace(
            '<link name="left_hip_virtual_2"/>',
            """<link name="left_hip_virtual_2"/>
  <link name="marker"><inertial><mass value="0.1"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="marker_joint" type="revolute"><parent link="left_hip_virtual_2"/>
    <child link="marker"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>""",
        )
    )
    path = tmp_path / "branching.urdf"
    path.write_text(text)
    with pytest.raises(RobotError) as error:
        load_robot(path, "floating")
    assert_one_line_robot_error(error, "links that move but weigh nothing: 'left_hip_virtual_2' (")


def test_urdf_without_links_and_urdf_compile_errors_say_what_to_do(tmp_path):
    empty = tmp_path / "empty.urdf"
    empty.write_text('<robot name="nothing"></robot>')
    with pytest.raises(RobotError) as error:
        load_robot(empty, "fixed")
    assert_one_line_robot_error(error, "the URDF has no link")
    # Principal moments 0.01, 0.01, 0.05: not the inertia of any body (A + B < C).
    lopsided = tmp_path / "lopsided.urdf"
    lopsided.write_text(
        _mesh_urdf("cube.obj").replace(
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>\n'
            '    <collision><origin xyz="0 0 0.2"/>',
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05"/></inertial>\n'
            '    <collision><origin xyz="0 0 0.2"/>',
        )
    )
    (tmp_path / "cube.obj").write_text(_CUBE_OBJ)
    with pytest.raises(RobotError) as error:
        load_robot(lopsided, "fixed")
    assert_one_line_robot_error(error, "<mujoco><compiler …/></mujoco> element of its <robot>")
    assert "balanceinertia" in str(error.value)


EXAMPLE_ROBOT_DATA_URDFS = {
    "g1": "g1_description/urdf/g1_29dof_rev_1_0.urdf",
    "human": "human_description/robots/human.urdf",  # 19 virtual links between its joints
}


def _example_robot_data_urdf(name: str) -> Path:
    """A URDF of example-robot-data (the `external` extra), or a skip."""
    import importlib.metadata

    try:
        distribution = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (pip install '.[external]')")
    return Path(
        distribution.locate_file(
            "cmeel.prefix/share/example-robot-data/robots/" + EXAMPLE_ROBOT_DATA_URDFS[name]
        )
    )


@pytest.mark.parametrize("urdf", ["biped", "virtual_hip", "g1", "human"])
def test_urdf_through_mujoco_is_the_robot_pinocchios_urdf_parser_reads(helpers, urdf, tmp_path):
    """Mass matrix, bias and every link's placement of a URDF loaded through MuJoCo's URDF
    compiler, against Pinocchio's own URDF parser at random states (a continuous joint is a
    (cos, sin) pair there; virtual links are bodies there)."""
    if urdf == "biped":
        path = BIPED
    elif urdf == "virtual_hip":
        path = virtual_hip_biped(tmp_path)
    else:
        path = _example_robot_data_urdf(urdf)
    ours = load_robot(path, "floating")
    theirs = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    data = theirs.createData()
    state = RobotState(ours)
    # Their velocity index of each of our velocity coordinates.
    joints = [theirs.joints[theirs.getJointId(joint.name)] for joint in ours.joints]
    order = list(range(6)) + [joint.idx_v for joint in joints]
    rng = np.random.default_rng(12)
    for _ in range(STATES):
        q, v = helpers.random_state(ours, rng, speed=1.5)
        q_theirs, v_theirs = pin.neutral(theirs), np.zeros(theirs.nv)
        q_theirs[0:7], v_theirs[0:6] = q[0:7], v[0:6]
        for ours_joint, joint in zip(ours.joints, joints, strict=True):
            angle = q[ours_joint.q_index]
            if joint.nq == 2:
                q_theirs[joint.idx_q : joint.idx_q + 2] = np.cos(angle), np.sin(angle)
            else:
                q_theirs[joint.idx_q] = angle
            v_theirs[joint.idx_v] = v[ours_joint.v_index]
        state.update(q, v)
        mass = pin.crba(theirs, data, q_theirs)[np.ix_(order, order)]
        bias = pin.nonLinearEffects(theirs, data, q_theirs, v_theirs)[order]
        helpers.assert_relative(state.mass_matrix, mass, PARITY_TOLERANCE, what="A")
        helpers.assert_relative(state.bias, bias, PARITY_TOLERANCE, what="h")
        pin.framesForwardKinematics(theirs, data, q_theirs)
        for link in ours.body_names:
            placement = state.frame_placement(ours.model.getFrameId(link, pin.FrameType.BODY))
            expected = data.oMf[theirs.getFrameId(link, pin.FrameType.BODY)]
            helpers.assert_relative(placement.homogeneous, expected.homogeneous, 1e-12, 1.0, link)


def test_an_installed_package_finds_its_own_copy_of_the_robots(tmp_path: Path) -> None:
    """A wheel installs robots/ inside the package (CMakeLists.txt); with no checkout around it,
    the bundled robots are read from there."""
    import shutil
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    installed = tmp_path / "site" / "wbcspec"
    shutil.copytree(root / "wbcspec", installed, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(root / "robots", installed / "robots")
    script = (
        "from wbcspec.robot import ROBOTS_DIR, bundled_robots; print(ROBOTS_DIR, *bundled_robots())"
    )
    result = subprocess.run(
        [sys.executable, "-c", script],
        env={"PYTHONPATH": str(tmp_path / "site"), "PATH": "/usr/bin:/bin"},
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    )
    assert result.stdout.split() == [str(installed / "robots"), "humanoid"]
