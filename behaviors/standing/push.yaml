# yaml-language-server: $schema=../../schema/behavior.schema.json
# A sideways push while standing: 100 N on the pelvis for 0.2 s (20 N s, about 0.3 m/s of the
# 68 kg robot's centre of mass). The feet stand wider than in the `stand` keyframe (hips rolled
# out 0.15 rad, ankles rolled back so the soles stay flat; the pelvis lowered to keep them on the
# floor): with the default 18 cm stance the push's capture point lands next to the outer sole
# edge and the robot tips over. The centre-of-mass gains are soft (0.5 Hz) so that the recovery
# asks for contact forces the feet can give; at 2 Hz it asks for more friction than the floor
# has and a foot slides 3 cm.
name: push
description: Survive a 100 N, 0.2 s sideways push at the pelvis while standing.
robot: humanoid
base: floating
duration: 4.0
rate: 1000
initial:
  keyframe: stand
  base_position: [0.0, 0.0, 0.936903]
  joints:
    left_hip_roll: 0.15
    left_ankle_roll: -0.15
    right_hip_roll: -0.15
    right_ankle_roll: 0.15
pushes:
  - body: pelvis_link
    force: [0.0, 100.0, 0.0]
    start: 1.0
    duration: 0.2
behaviors:
  - name: balance
    type: com
    priority: 0
    gains: {frequency: 0.5, damping_ratio: 1.0}
    target: hold
  - name: posture
    type: posture
    priority: 1
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
