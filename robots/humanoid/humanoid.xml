<!--
  wbcspec humanoid: a simple 29-DOF torque-controlled humanoid (original design).
  Convention: x forward, y left, z up. Pitch joints about y, roll about x, yaw about z.
  Masses/inertias are computed from the primitive geoms (capsule/box/ellipsoid), no <inertial>.
  Default (qpos0) pelvis position equals the "stand" keyframe pelvis height, so a fixed-base
  variant (free joint removed) welds the pelvis where it stands in the keyframe.
  Leg geometry: sole -> ankle 0.08 m, shin 0.40 m, thigh 0.41 m, hip 0.06 m below pelvis origin.
  Pelvis height in the keyframe = 0.81*cos(0.1) + 0.08 + 0.06 = 0.9459534 m.
-->
<mujoco model="wbcspec_humanoid">
  <compiler inertiafromgeom="true" autolimits="true" angle="radian"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="robot">
      <geom contype="1" conaffinity="0" condim="3" friction="1.0 0.005 0.0001"/>
      <joint type="hinge" damping="0"/>
      <motor gear="1"/>
      <default class="leg">
        <joint armature="0.1"/>
      </default>
      <default class="waist">
        <joint armature="0.1"/>
      </default>
      <default class="arm">
        <joint armature="0.05"/>
      </default>
      <default class="wrist">
        <joint armature="0.01"/>
      </default>
      <default class="neck">
        <joint armature="0.01"/>
      </default>
      <default class="foot">
        <geom type="box" condim="3" friction="1.0 0.005 0.0001" rgba="0.15 0.15 0.18 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="pelvis_link" pos="0 0 0.9459534" childclass="robot">
      <freejoint name="root"/>
      <geom name="pelvis_geom" type="ellipsoid" size="0.10 0.15 0.08" mass="10" rgba="0.35 0.38 0.45 1"/>
      <site name="pelvis" pos="0 0 0" size="0.01" rgba="1 0 0 1"/>

      <!-- ============================ torso ============================ -->
      <body name="torso_link" pos="0 0 0.08">
        <joint name="waist_yaw"   class="waist" axis="0 0 1" range="-1.0 1.0"/>
        <joint name="waist_roll"  class="waist" axis="1 0 0" range="-0.5 0.5"/>
        <joint name="waist_pitch" class="waist" axis="0 1 0" range="-0.5 1.2"/>
        <geom name="abdomen_geom" type="capsule" fromto="0 -0.06 0.07 0 0.06 0.07" size="0.09" mass="7" rgba="0.25 0.42 0.65 1"/>
        <geom name="chest_geom" type="ellipsoid" pos="0 0 0.26" size="0.11 0.15 0.15" mass="17" rgba="0.25 0.42 0.65 1"/>
        <site name="chest" pos="0.10 0 0.25" size="0.01" rgba="1 0 0 1"/>

        <body name="head_link" pos="0 0 0.43">
          <joint name="neck_yaw"   class="neck" axis="0 0 1" range="-1.3 1.3"/>
          <joint name="neck_pitch" class="neck" axis="0 1 0" range="-0.8 1.0"/>
          <geom name="neck_geom" type="capsule" fromto="0 0 -0.02 0 0 0.06" size="0.05" mass="1.2" rgba="0.90 0.75 0.62 1"/>
          <geom name="head_geom" type="ellipsoid" pos="0.015 0 0.125" size="0.10 0.08 0.115" mass="4.2" rgba="0.90 0.75 0.62 1"/>
          <site name="head" pos="0.015 0 0.125" size="0.01" rgba="1 0 0 1"/>
        </body>

        <!-- left arm -->
        <body name="left_upper_arm_link" pos="0 0.19 0.37">
          <joint name="left_shoulder_pitch" class="arm" axis="0 1 0" range="-3.0 1.0"/>
          <joint name="left_shoulder_roll"  class="arm" axis="1 0 0" range="-0.4 2.8"/>
          <joint name="left_shoulder_yaw"   class="arm" axis="0 0 1" range="-1.5 1.5"/>
          <geom name="left_upper_arm_geom" type="capsule" fromto="0 0 -0.02 0 0 -0.27" size="0.045" mass="1.9" rgba="0.55 0.65 0.80 1"/>
          <body name="left_forearm_link" pos="0 0 -0.29">
            <joint name="left_elbow" class="arm" axis="0 1 0" range="-2.6 0.05"/>
            <geom name="left_forearm_geom" type="capsule" fromto="0 0 -0.02 0 0 -0.23" size="0.037" mass="1.1" rgba="0.55 0.65 0.80 1"/>
            <site name="left_elbow" pos="0 0 0" size="0.01" rgba="1 0 0 1"/>
            <body name="left_hand_link" pos="0 0 -0.25">
              <joint name="left_wrist_pitch" class="wrist" axis="0 1 0" range="-1.0 1.0"/>
              <joint name="left_wrist_roll"  class="wrist" axis="1 0 0" range="-0.6 0.6"/>
              <geom name="left_hand_geom" type="box" pos="0 0 -0.08" size="0.045 0.016 0.08" mass="0.45" rgba="0.90 0.75 0.62 1"/>
              <site name="left_hand" pos="0 0 -0.07" size="0.01" rgba="1 0 0 1"/>
            </body>
          </body>
        </body>

        <!-- right arm (mirror of left about the x-z plane) -->
        <body name="right_upper_arm_link" pos="0 -0.19 0.37">
          <joint name="right_shoulder_pitch" class="arm" axis="0 1 0" range="-3.0 1.0"/>
          <joint name="right_shoulder_roll"  class="arm" axis="1 0 0" range="-2.8 0.4"/>
          <joint name="right_shoulder_yaw"   class="arm" axis="0 0 1" range="-1.5 1.5"/>
          <geom name="right_upper_arm_geom" type="capsule" fromto="0 0 -0.02 0 0 -0.27" size="0.045" mass="1.9" rgba="0.55 0.65 0.80 1"/>
          <body name="right_forearm_link" pos="0 0 -0.29">
            <joint name="right_elbow" class="arm" axis="0 1 0" range="-2.6 0.05"/>
            <geom name="right_forearm_geom" type="capsule" fromto="0 0 -0.02 0 0 -0.23" size="0.037" mass="1.1" rgba="0.55 0.65 0.80 1"/>
            <site name="right_elbow" pos="0 0 0" size="0.01" rgba="1 0 0 1"/>
            <body name="right_hand_link" pos="0 0 -0.25">
              <joint name="right_wrist_pitch" class="wrist" axis="0 1 0" range="-1.0 1.0"/>
              <joint name="right_wrist_roll"  class="wrist" axis="1 0 0" range="-0.6 0.6"/>
              <geom name="right_hand_geom" type="box" pos="0 0 -0.08" size="0.045 0.016 0.08" mass="0.45" rgba="0.90 0.75 0.62 1"/>
              <site name="right_hand" pos="0 0 -0.07" size="0.01" rgba="1 0 0 1"/>
            </body>
          </body>
        </body>
      </body>

      <!-- ============================ left leg ============================ -->
      <body name="left_thigh_link" pos="0 0.09 -0.06">
        <joint name="left_hip_yaw"   class="leg" axis="0 0 1" range="-0.7 1.0"/>
        <joint name="left_hip_roll"  class="leg" axis="1 0 0" range="-0.5 0.8"/>
        <joint name="left_hip_pitch" class="leg" axis="0 1 0" range="-2.5 0.5"/>
        <geom name="left_thigh_geom" type="capsule" fromto="0 0 -0.03 0 0 -0.37" size="0.065" mass="6.8" rgba="0.35 0.38 0.45 1"/>
        <body name="left_shin_link" pos="0 0 -0.41">
          <joint name="left_knee" class="leg" axis="0 1 0" range="0 2.5"/>
          <geom name="left_shin_geom" type="capsule" fromto="0 0 -0.03 0 0 -0.36" size="0.045" mass="3.2" rgba="0.55 0.58 0.65 1"/>
          <body name="left_foot_link" pos="0 0 -0.40">
            <joint name="left_ankle_pitch" class="leg" axis="0 1 0" range="-0.7 0.9"/>
            <joint name="left_ankle_roll"  class="leg" axis="1 0 0" range="-0.4 0.4"/>
            <geom name="left_foot_geom" class="foot" pos="0.05 0 -0.055" size="0.12 0.05 0.025" mass="1.0"/>
            <site name="left_foot" pos="0.05 0 -0.08" size="0.01" rgba="1 0 0 1"/>
          </body>
        </body>
      </body>

      <!-- ============================ right leg ============================ -->
      <body name="right_thigh_link" pos="0 -0.09 -0.06">
        <joint name="right_hip_yaw"   class="leg" axis="0 0 1" range="-1.0 0.7"/>
        <joint name="right_hip_roll"  class="leg" axis="1 0 0" range="-0.8 0.5"/>
        <joint name="right_hip_pitch" class="leg" axis="0 1 0" range="-2.5 0.5"/>
        <geom name="right_thigh_geom" type="capsule" fromto="0 0 -0.03 0 0 -0.37" size="0.065" mass="6.8" rgba="0.35 0.38 0.45 1"/>
        <body name="right_shin_link" pos="0 0 -0.41">
          <joint name="right_knee" class="leg" axis="0 1 0" range="0 2.5"/>
          <geom name="right_shin_geom" type="capsule" fromto="0 0 -0.03 0 0 -0.36" size="0.045" mass="3.2" rgba="0.55 0.58 0.65 1"/>
          <body name="right_foot_link" pos="0 0 -0.40">
            <joint name="right_ankle_pitch" class="leg" axis="0 1 0" range="-0.7 0.9"/>
            <joint name="right_ankle_roll"  class="leg" axis="1 0 0" range="-0.4 0.4"/>
            <geom name="right_foot_geom" class="foot" pos="0.05 0 -0.055" size="0.12 0.05 0.025" mass="1.0"/>
            <site name="right_foot" pos="0.05 0 -0.08" size="0.01" rgba="1 0 0 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="waist_yaw"            joint="waist_yaw"            class="robot" ctrlrange="-150 150"/>
    <motor name="waist_roll"           joint="waist_roll"           class="robot" ctrlrange="-150 150"/>
    <motor name="waist_pitch"          joint="waist_pitch"          class="robot" ctrlrange="-150 150"/>
    <motor name="neck_yaw"             joint="neck_yaw"             class="robot" ctrlrange="-20 20"/>
    <motor name="neck_pitch"           joint="neck_pitch"           class="robot" ctrlrange="-20 20"/>
    <motor name="left_shoulder_pitch"  joint="left_shoulder_pitch"  class="robot" ctrlrange="-80 80"/>
    <motor name="left_shoulder_roll"   joint="left_shoulder_roll"   class="robot" ctrlrange="-80 80"/>
    <motor name="left_shoulder_yaw"    joint="left_shoulder_yaw"    class="robot" ctrlrange="-80 80"/>
    <motor name="left_elbow"           joint="left_elbow"           class="robot" ctrlrange="-60 60"/>
    <motor name="left_wrist_pitch"     joint="left_wrist_pitch"     class="robot" ctrlrange="-20 20"/>
    <motor name="left_wrist_roll"      joint="left_wrist_roll"      class="robot" ctrlrange="-20 20"/>
    <motor name="right_shoulder_pitch" joint="right_shoulder_pitch" class="robot" ctrlrange="-80 80"/>
    <motor name="right_shoulder_roll"  joint="right_shoulder_roll"  class="robot" ctrlrange="-80 80"/>
    <motor name="right_shoulder_yaw"   joint="right_shoulder_yaw"   class="robot" ctrlrange="-80 80"/>
    <motor name="right_elbow"          joint="right_elbow"          class="robot" ctrlrange="-60 60"/>
    <motor name="right_wrist_pitch"    joint="right_wrist_pitch"    class="robot" ctrlrange="-20 20"/>
    <motor name="right_wrist_roll"     joint="right_wrist_roll"     class="robot" ctrlrange="-20 20"/>
    <motor name="left_hip_yaw"         joint="left_hip_yaw"         class="robot" ctrlrange="-200 200"/>
    <motor name="left_hip_roll"        joint="left_hip_roll"        class="robot" ctrlrange="-200 200"/>
    <motor name="left_hip_pitch"       joint="left_hip_pitch"       class="robot" ctrlrange="-200 200"/>
    <motor name="left_knee"            joint="left_knee"            class="robot" ctrlrange="-250 250"/>
    <motor name="left_ankle_pitch"     joint="left_ankle_pitch"     class="robot" ctrlrange="-120 120"/>
    <motor name="left_ankle_roll"      joint="left_ankle_roll"      class="robot" ctrlrange="-120 120"/>
    <motor name="right_hip_yaw"        joint="right_hip_yaw"        class="robot" ctrlrange="-200 200"/>
    <motor name="right_hip_roll"       joint="right_hip_roll"       class="robot" ctrlrange="-200 200"/>
    <motor name="right_hip_pitch"      joint="right_hip_pitch"      class="robot" ctrlrange="-200 200"/>
    <motor name="right_knee"           joint="right_knee"           class="robot" ctrlrange="-250 250"/>
    <motor name="right_ankle_pitch"    joint="right_ankle_pitch"    class="robot" ctrlrange="-120 120"/>
    <motor name="right_ankle_roll"     joint="right_ankle_roll"     class="robot" ctrlrange="-120 120"/>
  </actuator>

  <!-- qpos: root pos (3), root quat w x y z (4), then joints in tree order:
       waist_yaw waist_roll waist_pitch | neck_yaw neck_pitch |
       L shoulder_pitch roll yaw, elbow, wrist_pitch roll | R same |
       L hip_yaw roll pitch, knee, ankle_pitch roll | R same -->
  <keyframe>
    <key name="stand"
         qpos="0 0 0.9459534  1 0 0 0
               0 0 0
               0 0
               0  0.1 0 -0.3 0 0
               0 -0.1 0 -0.3 0 0
               0 0 -0.1 0.2 -0.1 0
               0 0 -0.1 0.2 -0.1 0"
         ctrl="0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
