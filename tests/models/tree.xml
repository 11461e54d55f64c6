<!--
  Test robot for wbcspec's model parity tests: a shape unlike the humanoid.
  * free-joint root body (the base);
  * "arm" body with THREE hinge joints at different anchors, with non-axis-aligned axes,
    and a ref offset on one of them (qpos0 != 0);
  * a slide joint on a tilted axis in a rotated body;
  * a branch: the base has two children, and the arm chain splits again;
  * armature on every hinge/slide, masses and inertias from geoms only (no <inertial>);
  * a site on the most distal body;
  * motors on the hinges, a range on every one-DOF joint, no damping, no springs.
-->
<mujoco model="wbcspec_test_tree">
  <compiler inertiafromgeom="true" autolimits="true" angle="radian"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <geom contype="1" conaffinity="0" density="800"/>
    <joint armature="0.02" damping="0"/>
  </default>

  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="1"/>
    <body name="base_link" pos="0.1 -0.2 1.0" quat="0.9659258 0 0.2588190 0">
      <freejoint name="root"/>
      <geom name="base_geom" type="box" size="0.12 0.08 0.05" mass="3.0"/>
      <site name="base_site" pos="0.05 0.02 0.03"/>

      <!-- three hinges in one body, different anchors and axes -->
      <body name="arm_link" pos="0.1 0.05 0.08" quat="0.9238795 0.3826834 0 0">
        <joint name="arm_a" type="hinge" pos="0 0 0" axis="0 0 1" range="-2 2" armature="0.05"/>
        <joint name="arm_b" type="hinge" pos="0.02 -0.01 0.03" axis="1 1 0" range="-1.5 1.2"
               ref="0.3"/>
        <joint name="arm_c" type="hinge" pos="-0.01 0.03 0.06" axis="0.3 -0.5 0.8"
               range="-1 1.4" armature="0.01"/>
        <geom name="arm_geom" type="capsule" fromto="0 0 0 0.05 0.02 0.3" size="0.03"/>
        <geom name="arm_knob" type="sphere" pos="0.03 -0.04 0.1" size="0.025" mass="0.2"/>

        <body name="forearm_link" pos="0.05 0.02 0.32" quat="0.8660254 0 0 0.5">
          <joint name="elbow" type="hinge" pos="0 0 0.01" axis="0 1 0.2" range="-2.2 0.4"/>
          <geom name="forearm_geom" type="capsule" fromto="0 0 0 0.22 0 0.05" size="0.022"/>

          <body name="slider_link" pos="0.22 0 0.05" quat="0.9848078 0.1736482 0 0">
            <joint name="slide" type="slide" axis="0.6 0 0.8" range="-0.05 0.08"
                   armature="0.3"/>
            <geom name="slider_geom" type="box" size="0.03 0.02 0.04" pos="0.01 0 0.02"/>
            <site name="tip" pos="0.02 0.01 0.07" quat="0.7071068 0 0.7071068 0"/>
          </body>

          <!-- branch inside the arm chain -->
          <body name="thumb_link" pos="0.1 0.02 0" quat="0.7071068 0 0 0.7071068">
            <joint name="thumb" type="hinge" axis="-0.4 0.9 0.1" range="-0.8 0.8"/>
            <geom name="thumb_geom" type="ellipsoid" size="0.04 0.015 0.02" pos="0.03 0 0"/>
            <site name="thumb_tip" pos="0.07 0 0"/>
          </body>
        </body>
      </body>

      <!-- second branch from the base -->
      <body name="leg_link" pos="-0.1 0 -0.05">
        <joint name="leg" type="hinge" pos="0 0 0.02" axis="0 1 0" range="-1.2 1.2"/>
        <geom name="leg_geom" type="cylinder" fromto="0 0 0 0 0 -0.35" size="0.03"/>
        <site name="foot" pos="0 0 -0.35"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="arm_a" joint="arm_a" ctrlrange="-30 30"/>
    <motor name="arm_b" joint="arm_b" ctrlrange="-30 30" gear="2"/>
    <motor name="arm_c" joint="arm_c" ctrlrange="-20 20"/>
    <motor name="elbow" joint="elbow" ctrlrange="-20 20"/>
    <motor name="thumb" joint="thumb" ctrlrange="-5 5"/>
    <motor name="leg" joint="leg" ctrlrange="-40 40"/>
  </actuator>
</mujoco>
