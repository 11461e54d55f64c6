<?xml version="1.0"?>
<!--
  Test robot for wbcspec's URDF loading: a small biped with what URDF files carry and MJCF
  models usually do not.
  * full inertia tensors (off-diagonal terms) at rotated inertial origins;
  * joint origins with rpy rotations, axes off the link axes;
  * revolute joints with effort limits (the motors' ctrlrange), one continuous joint
    (no position limit) and one prismatic joint;
  * links joined by fixed joints (the soles, a sensor mount): they stay bodies, so their names
    are frames;
  * collision geometry of every URDF kind but meshes (box, cylinder, sphere), overlapping
    between neighbouring links.
-->
<robot name="test_biped">
  <link name="pelvis">
    <inertial>
      <origin xyz="0.01 0 0.02" rpy="0.1 0 0.2"/>
      <mass value="6.0"/>
      <inertia ixx="0.05" ixy="0.002" ixz="-0.001" iyy="0.04" iyz="0.0015" izz="0.03"/>
    </inertial>
    <collision>
      <geometry><box size="0.2 0.3 0.12"/></geometry>
    </collision>
  </link>
  <link name="imu_mount">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="imu_joint" type="fixed">
    <origin xyz="0 0 0.06" rpy="0 0 0.3"/>
    <parent link="pelvis"/>
    <child link="imu_mount"/>
  </joint>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.15"/>
      <mass value="8.0"/>
      <inertia ixx="0.12" ixy="0" ixz="0.003" iyy="0.1" iyz="0" izz="0.06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.15"/>
      <geometry><cylinder radius="0.1" length="0.3"/></geometry>
    </collision>
  </link>
  <joint name="waist" type="continuous">
    <origin xyz="0 0 0.06"/>
    <parent link="pelvis"/>
    <child link="torso"/>
    <axis xyz="0 0 1"/>
    <limit effort="40" velocity="10"/>
  </joint>
  <link name="sensor">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="2e-4" ixy="0" ixz="0" iyy="2e-4" iyz="0" izz="2e-4"/>
    </inertial>
    <collision><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="sensor_slide" type="prismatic">
    <origin xyz="0.08 0 0.28" rpy="0 0.2 0"/>
    <parent link="torso"/>
    <child link="sensor"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.02" upper="0.04" effort="15" velocity="1"/>
  </joint>
  <link name="left_thigh">
    <inertial>
      <origin xyz="0 0 -0.18" rpy="0.05 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.03" ixy="0.0005" ixz="0" iyy="0.03" iyz="0" izz="0.004"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.18"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry>
    </collision>
  </link>
  <joint name="left_hip" type="revolute">
    <origin xyz="0 0.1 -0.06" rpy="0.05 0 0"/>
    <parent link="pelvis"/>
    <child link="left_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.0" effort="120" velocity="10"/>
  </joint>
  <link name="left_shin">
    <inertial>
      <origin xyz="0 0 -0.2"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0.0003" izz="0.002"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.2"/>
      <geometry><cylinder radius="0.04" length="0.4"/></geometry>
    </collision>
  </link>
  <joint name="left_knee" type="revolute">
    <origin xyz="0 0 -0.38"/>
    <parent link="left_thigh"/>
    <child link="left_shin"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.2" effort="100" velocity="10"/>
  </joint>
  <link name="left_foot">
    <inertial>
      <origin xyz="0.03 0 -0.03"/>
      <mass value="0.8"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.003"/>
    </inertial>
    <collision>
      <origin xyz="0.03 0 -0.03"/>
      <geometry><box size="0.2 0.08 0.03"/></geometry>
    </collision>
  </link>
  <joint name="left_ankle" type="revolute">
    <origin xyz="0 0 -0.4"/>
    <parent link="left_shin"/>
    <child link="left_foot"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="50" velocity="10"/>
  </joint>
  <link name="left_sole"/>
  <joint name="left_sole_joint" type="fixed">
    <origin xyz="0.03 0 -0.045"/>
    <parent link="left_foot"/>
    <child link="left_sole"/>
  </joint>
  <link name="right_thigh">
    <inertial>
      <origin xyz="0 0 -0.18" rpy="-0.05 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.03" ixy="-0.0005" ixz="0" iyy="0.03" iyz="0" izz="0.004"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.18"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry>
    </collision>
  </link>
  <joint name="right_hip" type="revolute">
    <origin xyz="0 -0.1 -0.06" rpy="-0.05 0 0"/>
    <parent link="pelvis"/>
    <child link="right_thigh"/>
    <axis xyz="0 1 0.1"/>
    <limit lower="-1.5" upper="1.0" effort="120" velocity="10"/>
  </joint>
  <link name="right_shin">
    <inertial>
      <origin xyz="0 0 -0.2"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="-0.0003" izz="0.002"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.2"/>
      <geometry><cylinder radius="0.04" length="0.4"/></geometry>
    </collision>
  </link>
  <joint name="right_knee" type="revolute">
    <origin xyz="0 0 -0.38"/>
    <parent link="right_thigh"/>
    <child link="right_shin"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.2" effort="100" velocity="10"/>
  </joint>
  <link name="right_foot">
    <inertial>
      <origin xyz="0.03 0 -0.03"/>
      <mass value="0.8"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.003"/>
    </inertial>
    <collision>
      <origin xyz="0.03 0 -0.03"/>
      <geometry><box size="0.2 0.08 0.03"/></geometry>
    </collision>
  </link>
  <joint name="right_ankle" type="revolute">
    <origin xyz="0 0 -0.4"/>
    <parent link="right_shin"/>
    <child link="right_foot"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="50" velocity="10"/>
  </joint>
  <link name="right_sole"/>
  <joint name="right_sole_joint" type="fixed">
    <origin xyz="0.03 0 -0.045"/>
    <parent link="right_foot"/>
    <child link="right_sole"/>
  </joint>
</robot>
