# yaml-language-server: $schema=../../schema/behavior.schema.json
# The paper's second experiment (Figs. 7-8): the left hand is held while a joint posture that
# cannot be reached without moving the hand is the lower-priority behavior. The dynamically
# consistent controller minimizes the posture error as far as the hand allows; under eq. (28)
# the posture error grows.
name: conflicting_posture
description: Left hand held; every joint pulled towards a posture that conflicts with the hand.
robot: humanoid
base: fixed
duration: 4.0
rate: 1000
initial:
  keyframe: stand
behaviors:
  - name: left_hand
    type: position
    frame: left_hand
    priority: 0
    gains: {frequency: 3.0, damping_ratio: 1.0}
    target: hold
  - name: posture       # reachable only by moving the hand: shadowed in 3 directions
    type: posture
    priority: 1
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target:
      offset:
        left_shoulder_pitch: -0.6
        left_shoulder_roll: 0.4
        left_elbow: -0.6
        waist_yaw: 0.3
        waist_pitch: 0.2
