# yaml-language-server: $schema=../../schema/behavior.schema.json
# The head follows the right hand while the left hand keeps its distance from it.
# - `look_at` points an axis of a frame at a point or at another frame: two coordinates (the
#   two angles off the axis), so the head's roll about its line of sight stays free.
# - `distance` controls one number, the distance between two points: the left hand may go
#   anywhere on the sphere around the right hand, and the posture below picks where.
name: look_and_keep_apart
description: Right hand on waypoints, head looking at it, left hand kept 35 cm from it.
robot: humanoid
base: fixed
duration: 4.0          # [s]
rate: 1000             # control rate [Hz]
initial:
  keyframe: stand
  joints:              # both arms forward: the hands start in front of the chest, 48 cm apart
    left_shoulder_pitch: -0.8
    left_elbow: -0.8
    right_shoulder_pitch: -0.8
    right_elbow: -0.8
behaviors:
  - name: right_hand
    type: position
    frame: right_hand
    priority: 0
    gains: {frequency: 3.0, damping_ratio: 1.0}
    target:
      waypoints:       # minimum-jerk through each point; times from the start [s]
        - {time: 1.5, value: [0.40, -0.25, 1.30]}
        - {time: 3.0, value: [0.45, -0.10, 1.20]}
  - name: gaze
    type: look_at
    frame: head
    axis: [1, 0, 0]    # the head's forward axis, in the head's coordinates
    at: right_hand     # a frame (its origin), or a world point [x, y, z]
    priority: 1
    gains: {frequency: 2.0, damping_ratio: 1.0}
  - name: hands_apart
    type: distance
    frame: left_hand
    to: right_hand
    priority: 1
    gains: {frequency: 2.0, damping_ratio: 1.0}
    target:
      value: [0.35]    # [m]; from 48 cm
  - name: posture
    type: posture
    priority: 2
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
