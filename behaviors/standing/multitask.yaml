# yaml-language-server: $schema=../../schema/behavior.schema.json
# The paper's Fig. 3 on a floating base: the same behaviors as behaviors/paper/multitask.yaml
# (hands held, centre of mass held for balance, 10 cm kept from a ball the torso turns towards),
# with the robot standing on its feet instead of bolted to the world. The feet are the supports
# (both by default), controlled above every behavior.
name: multitask_standing
description: Standing on both feet; hands fixed, centre of mass held, 10 cm kept from a ball the left arm turns towards.
robot: humanoid
base: floating
duration: 4.0
rate: 1000
initial:
  keyframe: stand
obstacles:
  - name: ball
    shape: sphere
    position: [0.0, 0.45, 1.05]
    size: [0.06]
behaviors:
  - name: keep_away     # acts only inside 10 cm of the ball
    type: obstacle
    bodies: [left_upper_arm_link, left_forearm_link, torso_link]
    obstacles: [ball]
    threshold: 0.10
    priority: 0
    gains: {frequency: 12.0, damping_ratio: 1.0}
  - name: joint_limits  # every joint kept off the ends of its range
    type: joint_limits
    priority: 1
  - name: left_hand
    type: position
    frame: left_hand
    priority: 2
    target: hold
  - name: right_hand
    type: position
    frame: right_hand
    priority: 2
    target: hold
  - name: balance
    type: com
    axes: xy
    priority: 3
    target: hold
  - name: turn          # drives the torso towards the ball
    type: posture
    joints: [waist_yaw, waist_roll]
    priority: 4
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target:
      sine: {amplitude: {waist_yaw: 0.0, waist_roll: 0.25}, frequency: 0.25}
  - name: posture
    type: posture
    priority: 5
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
