# The hand driven straight through a box; an obstacle barrier keeps it out.
name: through_box
robot: humanoid
base: fixed
duration: 3.0
rate: 1000
initial:
  keyframe: stand
  joints: {left_elbow: -1.0, left_shoulder_pitch: 0.3}
obstacles:
  - {name: box, shape: box, position: [0.34, 0.25, 1.0], size: [0.04, 0.12, 0.10]}
behaviors:
  - name: clear_box
    type: obstacle
    bodies: [left_hand_link, left_forearm_link]
    obstacles: [box]
    threshold: 0.04
    priority: 0
    gains: {frequency: 8.0, damping_ratio: 1.0}
  - name: reach
    type: position
    frame: left_hand
    priority: 1
    gains: {frequency: 3.0, damping_ratio: 1.0}
    target:
      value: [0.55, 0.22, 1.0]
  - name: posture
    type: posture
    priority: 2
    target: hold
