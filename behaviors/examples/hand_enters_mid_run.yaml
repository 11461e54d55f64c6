# yaml-language-server: $schema=../../schema/behavior.schema.json
# A behavior that enters and leaves mid-run. At 1 s the right hand's pose behavior blends in over
# 0.5 s toward a target 15 cm up and 10 cm forward of where the hand is at that moment, keeping
# its orientation; from 3.5 s it blends out, and the posture below, which has held its start
# value all along, takes the arm back. The target is a step: the blend itself shapes the start of
# the motion. While it blends, the torque is interpolated between the stack without the hand and
# the stack with it fully active, so the hand is under way by mid-blend (about 2 cm up and 1 cm
# forward at 1.25 s) and neither event makes a torque jump (at most 0.05 N m from one 1 ms tick
# to the next during either blend).
# One level below the hand, the centre of mass is held over the feet (x, y) and the head turns
# 0.4 rad to the right; neck and waist yaw share the turn. Effort shares the posture's level
# with a small weight: the posture's pull is traded against joint torque, so the body sags a
# little where holding it would cost torque.
name: hand_enters_mid_run
description: Right-hand pose enters at 1 s and leaves at 4 s; CoM held; head turned; posture vs effort.
robot: humanoid
base: fixed
duration: 6.0
rate: 1000
initial:
  keyframe: stand
  joints:
    right_elbow: -1.0
    right_shoulder_pitch: 0.3
behaviors:
  - name: lift
    type: pose
    frame: right_hand
    priority: 0
    gains: {stiffness: 100, damping: 20}    # K_p [1/s^2], K_d [1/s]: 1.6 Hz, critical
    start: 1.0           # [s]
    stop: 4.0            # [s]: fully gone at this time
    blend: 0.5           # [s]: fade in over [1, 1.5] s, fade out over [3.5, 4] s
    target:
      # Relative to the pose at the behavior's start (1 s): [dx, dy, dz] in world [m], then a
      # rotation vector [rad].
      offset: [0.10, 0.0, 0.15, 0.0, 0.0, 0.0]
  - name: balance
    type: com
    axes: xy
    priority: 1
    gains: {frequency: 2.0, damping_ratio: 1.0}
    target: hold
  - name: look
    type: orientation
    frame: head
    priority: 1
    gains: {frequency: 1.5, damping_ratio: 1.0}
    target:
      offset: [0.0, 0.0, -0.4]   # rotation vector [rad], world axes: turn 0.4 rad right, at once
  - name: posture
    type: posture
    priority: 2
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
  - name: effort
    type: effort
    priority: 2          # same level as the posture: traded off by weight
    weight: 0.01
