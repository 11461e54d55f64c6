# yaml-language-server: $schema=../../../schema/behavior.schema.json
# A fixed-base humanoid reaching with both hands while keeping its posture: every vector target
# form on position, orientation, pose and com behaviors.
name: reach_and_posture
description: Reach forward with the left hand, wave the right one, keep the rest still.
robot: humanoid
base: fixed
duration: 6.5
rate: 1e3
controller: dynamically_consistent
initial:
  keyframe: stand
  joints:
    left_elbow: -0.3
    right_elbow: -0.3
behaviors:
  - name: left_hand_reach
    type: position
    priority: 1
    frame: left_hand
    point: [0.0, 0.0, 0.05]
    target:
      waypoints:
        - {time: 1.0, value: [0.35, 0.2, 1.1]}
        - {time: 2.5, value: [0.45, 0.1, 1.2]}
    gains: {frequency: 3.0, damping_ratio: 0.9}
    start: 0.5
    stop: 5.0
    blend: 0.3
  - name: right_hand_wave
    type: position
    priority: 1
    weight: 2.5
    frame: right_hand
    axes: yz
    target:
      sine: {amplitude: [0.1, 0.05], frequency: [0.5, 1.0], phase: 0.0}
      offset: [0.0, 0.1]
  - name: right_hand_lift
    type: position
    priority: 2
    frame: right_hand
    axes: z
    target: {offset: [0.05]}
  - name: left_foot_stay
    type: position
    priority: 0
    frame: left_foot
    target: {value: [0.0, 0.1, 0.0]}
  - name: left_hand_level
    type: orientation
    priority: 2
    frame: left_hand
    target: {value: [1, 0, 0, 0]}
    gains: {stiffness: 100, damping: 20}
  - name: torso_turn
    type: orientation
    priority: 3
    frame: torso
    target: {offset: [0.0, 0.0, 0.2]}
  - name: head_nod
    type: orientation
    priority: 3
    frame: head
    target:
      sine: {amplitude: [0.0, 0.2, 0.0], frequency: 0.25}
  - name: head_look
    type: orientation
    priority: 4
    frame: head
    target:
      waypoints:
        - {time: 0.0, value: [0.0, 0.0, 0.0]}
        - {time: 2.0, value: [0.0, 0.0, 0.4]}
      relative: true
  - name: pelvis_pose
    type: pose
    priority: 0
    frame: pelvis
    target: {value: [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]}
  - name: com_hold
    type: com
    priority: 0
    axes: xy
    target: hold
  - name: rest_posture
    type: posture
    priority: 5
    weight: 0.1
    target: hold
  - name: gaze
    type: look_at
    priority: 4
    frame: head
    axis: [1, 0, 0]
    at: left_hand
    at_point: [0.0, 0.0, 0.05]
  - name: gaze_ahead
    type: look_at
    priority: 5
    frame: head
    at: [2.0, 0.0, 1.5]
  - name: hands_apart
    type: distance
    priority: 4
    frame: left_hand
    to: right_hand
    to_point: [0.0, 0.0, 0.02]
    target:
      value: [0.4]
  - name: effort
    type: effort
    priority: 6
    weight: 1.0e-3
