<!--
  Test robot for the passive-force parity tests: every joint force MuJoCo applies outside the
  rigid-body dynamics that the controller models.
  * free-joint root body whose joint has damping (MuJoCo damps qvel, world-frame linear part);
  * hinges with springs (stiffness), some with a rest position (springref) away from their
    zero and one with a ref offset too, so qpos0, springref and 0 all differ;
  * a slide joint with a spring and a damper;
  * a fixed tendon with no range, stiffness, damping or actuator: it exerts no force;
  * motors on the hinges.
-->
<mujoco model="wbcspec_test_springs">
  <compiler inertiafromgeom="true" autolimits="true" angle="radian"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <geom contype="1" conaffinity="0" density="800"/>
    <joint armature="0.02" damping="0.7"/>
  </default>

  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="1"/>
    <body name="base_link" pos="0 0 0.8">
      <joint name="root" type="free" damping="0.3" armature="0"/>
      <geom name="base_geom" type="box" size="0.1 0.08 0.05" mass="2.0"/>
      <body name="upper" pos="0.05 0 0.05" quat="0.9238795 0 0.3826834 0">
        <joint name="shoulder" type="hinge" axis="0 1 0" range="-2 2" stiffness="12"
               springref="0.4" damping="1.5"/>
        <joint name="twist" type="hinge" pos="0 0.01 0.02" axis="0.2 0.1 1" range="-1.5 1.5"
               stiffness="3" ref="0.25" springref="-0.3"/>
        <geom name="upper_geom" type="capsule" fromto="0 0 0 0 0 0.25" size="0.03"/>
        <body name="lower" pos="0 0 0.25">
          <joint name="elbow" type="hinge" axis="1 0 0" range="-2.2 0.4" stiffness="5"/>
          <geom name="lower_geom" type="capsule" fromto="0 0 0 0.2 0 0" size="0.025"/>
          <body name="slider" pos="0.2 0 0">
            <joint name="extend" type="slide" axis="1 0 0" range="-0.05 0.08" stiffness="200"
                   springref="0.02" damping="4"/>
            <geom name="slider_geom" type="box" size="0.03 0.02 0.02"/>
            <site name="tip" pos="0.04 0 0"/>
          </body>
        </body>
      </body>
      <body name="leg" pos="0 0.05 -0.05">
        <joint name="hip" type="hinge" axis="1 0 0" range="-1 1" damping="0"/>
        <geom name="leg_geom" type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="coupling">
      <joint joint="shoulder" coef="1"/>
      <joint joint="elbow" coef="-0.5"/>
    </fixed>
  </tendon>

  <actuator>
    <motor name="shoulder" joint="shoulder" ctrlrange="-30 30"/>
    <motor name="twist" joint="twist" ctrlrange="-10 10"/>
    <motor name="elbow" joint="elbow" ctrlrange="-20 20"/>
    <motor name="hip" joint="hip" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
