# yaml-language-server: $schema=../../schema/behavior.schema.json
# A push at the pelvis from the `stand` keyframe's 18 cm stance, held without stepping: 0.2 s of
# 104 N forwards (20.9 N s, 60 % of the capture-point bound forwards that `wbc check` prints).
# The supports' wrenches stay admissible (friction, never pulling, centre of pressure inside the
# soles); when the soles cannot give what the behaviors ask, the posture gives way first (the
# upper body turns: the hip strategy), then the centre of mass. The centre of mass is held at
# 1 Hz: stiffer, it asks more than the soles' edges allow for longer after the push.
# To push from another direction θ (0° forwards, 90° to the left), set the force to
# [F cos θ, F sin θ, 0] with F = fraction x bound(θ) / 0.2 s (the README's table).
name: push_hold
description: Hold a 0.2 s pelvis push of 60 % of the capture-point bound from the keyframe stance.
robot: humanoid
base: floating
duration: 3.0
rate: 1000
initial:
  keyframe: stand
pushes:
  - body: pelvis_link
    force: [104.0, 0.0, 0.0]
    start: 0.5
    duration: 0.2
behaviors:
  - name: balance
    type: com
    priority: 0
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
  - name: posture
    type: posture
    priority: 1
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
