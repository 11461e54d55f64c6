<!--
  Test robot: a four-legged base on point feet (sphere feet, a site at each sphere's lowest
  point), for supports declared as point contacts. Thigh and shin 0.15 m; at the `stand`
  keyframe (hips pitched 0.5 rad, knees -1.0 rad) the feet are under the hips and the sites on
  the floor.
-->
<mujoco model="wbcspec_test_point_feet">
  <compiler autolimits="true" angle="radian"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <default>
    <geom contype="1" conaffinity="0" condim="3" friction="1.0 0.005 0.0001"/>
    <joint type="hinge" armature="0.01" damping="0.1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="1"/>
    <body name="torso" pos="0 0 0.28327">
      <freejoint name="root"/>
      <geom name="torso_geom" type="box" size="0.2 0.12 0.05" mass="8.0"/>
      <body name="front_left_thigh" pos="0.15 0.1 0">
        <joint name="front_left_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
        <joint name="front_left_hip_pitch" axis="0 1 0" range="-1.5 1.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.02" mass="0.4"/>
        <body name="front_left_shin" pos="0 0 -0.15">
          <joint name="front_left_knee" axis="0 1 0" range="-2.4 0.2"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.015" mass="0.2"/>
          <geom name="front_left_foot_geom" type="sphere" pos="0 0 -0.15" size="0.02" mass="0.05"/>
          <site name="front_left_foot" pos="0 0 -0.17" size="0.005"/>
        </body>
      </body>
      <body name="front_right_thigh" pos="0.15 -0.1 0">
        <joint name="front_right_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
        <joint name="front_right_hip_pitch" axis="0 1 0" range="-1.5 1.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.02" mass="0.4"/>
        <body name="front_right_shin" pos="0 0 -0.15">
          <joint name="front_right_knee" axis="0 1 0" range="-2.4 0.2"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.015" mass="0.2"/>
          <geom name="front_right_foot_geom" type="sphere" pos="0 0 -0.15" size="0.02" mass="0.05"/>
          <site name="front_right_foot" pos="0 0 -0.17" size="0.005"/>
        </body>
      </body>
      <body name="hind_left_thigh" pos="-0.15 0.1 0">
        <joint name="hind_left_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
        <joint name="hind_left_hip_pitch" axis="0 1 0" range="-1.5 1.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.02" mass="0.4"/>
        <body name="hind_left_shin" pos="0 0 -0.15">
          <joint name="hind_left_knee" axis="0 1 0" range="-2.4 0.2"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.015" mass="0.2"/>
          <geom name="hind_left_foot_geom" type="sphere" pos="0 0 -0.15" size="0.02" mass="0.05"/>
          <site name="hind_left_foot" pos="0 0 -0.17" size="0.005"/>
        </body>
      </body>
      <body name="hind_right_thigh" pos="-0.15 -0.1 0">
        <joint name="hind_right_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
        <joint name="hind_right_hip_pitch" axis="0 1 0" range="-1.5 1.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.02" mass="0.4"/>
        <body name="hind_right_shin" pos="0 0 -0.15">
          <joint name="hind_right_knee" axis="0 1 0" range="-2.4 0.2"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.015" mass="0.2"/>
          <geom name="hind_right_foot_geom" type="sphere" pos="0 0 -0.15" size="0.02" mass="0.05"/>
          <site name="hind_right_foot" pos="0 0 -0.17" size="0.005"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="front_left_hip_roll" joint="front_left_hip_roll" ctrlrange="-40 40"/>
    <motor name="front_left_hip_pitch" joint="front_left_hip_pitch" ctrlrange="-40 40"/>
    <motor name="front_left_knee" joint="front_left_knee" ctrlrange="-40 40"/>
    <motor name="front_right_hip_roll" joint="front_right_hip_roll" ctrlrange="-40 40"/>
    <motor name="front_right_hip_pitch" joint="front_right_hip_pitch" ctrlrange="-40 40"/>
    <motor name="front_right_knee" joint="front_right_knee" ctrlrange="-40 40"/>
    <motor name="hind_left_hip_roll" joint="hind_left_hip_roll" ctrlrange="-40 40"/>
    <motor name="hind_left_hip_pitch" joint="hind_left_hip_pitch" ctrlrange="-40 40"/>
    <motor name="hind_left_knee" joint="hind_left_knee" ctrlrange="-40 40"/>
    <motor name="hind_right_hip_roll" joint="hind_right_hip_roll" ctrlrange="-40 40"/>
    <motor name="hind_right_hip_pitch" joint="hind_right_hip_pitch" ctrlrange="-40 40"/>
    <motor name="hind_right_knee" joint="hind_right_knee" ctrlrange="-40 40"/>
  </actuator>
  <keyframe>
    <key name="stand" qpos="0 0 0.28327 1 0 0 0 0 0.5 -1.0 0 0.5 -1.0 0 0.5 -1.0 0 0.5 -1.0"/>
  </keyframe>
</mujoco>
