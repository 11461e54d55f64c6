# yaml-language-server: $schema=../../schema/behavior.schema.json
# A standing sequence: lower the centre of mass 6 cm, reach forward with the right hand while
# low, bring the hand back, stand up again. Each phase waits for the robot: the squat ends once
# the CoM is within 3 mm of its goal for 0.2 s, the reach once the hand is within 5 mm.
# - The supports (both soles) and the CoM come first, the chest's orientation and the hand
#   next: the reach acts in what balance leaves.
# - A phase that adds a behavior fades it in over `blend`; a removed one fades out.
name: squat_and_reach
description: Squat 6 cm, reach forward while low, retract, stand up; each phase waits for it.
robot: humanoid
base: floating
duration: 10.0         # [s], at the most: the run ends with the sequence
rate: 1000
initial:
  keyframe: stand
behaviors:
  - name: balance
    type: com
    priority: 0
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
  - name: upright      # the chest keeps its orientation: the legs do the squatting
    type: orientation
    frame: chest
    priority: 1
    gains: {frequency: 2.0, damping_ratio: 1.0}
    target: hold
  - name: posture
    type: posture
    priority: 2
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
phases:
  - name: squat
    change:
      - name: balance
        target:
          relative: true
          waypoints: [{time: 1.5, value: [0.0, 0.0, -0.06]}]
    until:
      - error_below: {behavior: balance, tolerance: 0.003, dwell: 0.2}   # [m], [s]
    timeout: {after: 4.0}
  - name: reach
    add:
      - name: hand
        type: position
        frame: right_hand
        priority: 1
        gains: {frequency: 3.0, damping_ratio: 1.0}
        target:
          relative: true
          waypoints: [{time: 1.2, value: [0.12, -0.05, 0.05]}]
    change:
      - name: balance
        target: hold   # where the CoM is when the reach begins
    until:
      - error_below: {behavior: hand, tolerance: 0.005, dwell: 0.2}
    timeout: {after: 4.0}
  - name: retract
    remove: [hand]     # fades out; the posture brings the arm back
    until:
      - elapsed: 1.0
  - name: stand_up
    change:
      - name: balance
        target:
          relative: true
          waypoints: [{time: 1.5, value: [0.0, 0.0, 0.06]}]
    until:
      - error_below: {behavior: balance, tolerance: 0.003, dwell: 0.2}
    timeout: {after: 4.0}
