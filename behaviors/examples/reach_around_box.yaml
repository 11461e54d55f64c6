# yaml-language-server: $schema=../../schema/behavior.schema.json
# Reach behind a box: the left hand goes up, over and down behind a box that stands in the way of
# the straight line to the goal. The path is three waypoints joined by minimum-jerk segments
# (each starts and ends at rest; velocity and acceleration are fed forward, so the hand stays
# within a millimetre of the path). The obstacle barrier is the most important behavior but acts
# only inside its 4 cm threshold: along this path the arm stays about 5 cm from the box, so the
# barrier is a safety net that never acts (`wbc check` lists it as "inactive").
name: reach_around_box
description: Left hand reaches over a box to a point behind it along minimum-jerk waypoints.
robot: humanoid
base: fixed
duration: 4.5
rate: 1000
initial:
  keyframe: stand
  joints:              # forearm forward: a straight arm would have to roll the torso to lift
    left_elbow: -1.0
    left_shoulder_pitch: 0.3
obstacles:
  - name: box
    shape: box
    position: [0.34, 0.25, 1.00]   # centre in world [m]
    size: [0.04, 0.12, 0.10]       # half sizes [m]
    rgba: [0.6, 0.45, 0.3, 1.0]
behaviors:
  - name: clear_box
    type: obstacle
    bodies: [left_hand_link, left_forearm_link]
    obstacles: [box]
    threshold: 0.04      # [m]: acts only closer than this
    priority: 0
    gains: {frequency: 8.0, damping_ratio: 1.0}
  - name: reach
    type: position
    frame: left_hand
    priority: 1
    gains: {frequency: 3.0, damping_ratio: 1.0}
    target:
      # Times are after the behavior's start [s]; values are world positions [m]. Before the
      # first waypoint the hand moves from where it starts.
      waypoints:
        - {time: 1.2, value: [0.16, 0.25, 1.20]}   # up, in front of the body
        - {time: 2.2, value: [0.36, 0.23, 1.30]}   # over the box
        - {time: 3.2, value: [0.50, 0.22, 1.20]}   # down behind it
  - name: posture
    type: posture
    priority: 2
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
