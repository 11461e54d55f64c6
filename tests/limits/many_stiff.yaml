# Thirty stiff behaviors in one level, most of them unreachable, from a straight-elbow start.
name: many_stiff
robot: humanoid
base: fixed
duration: 3.0
rate: 1000
initial:
  keyframe: stand
  joints: {left_elbow: 0.0, right_elbow: 0.0}
behaviors:
  - {name: b0, type: position, frame: left_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.30, -0.60, 0.60]}}
  - {name: b1, type: position, frame: right_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.40, -0.56, 0.63]}}
  - {name: b2, type: position, frame: head, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.50, -0.52, 0.66]}}
  - {name: b3, type: position, frame: left_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.60, -0.48, 0.69]}}
  - {name: b4, type: position, frame: right_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.70, -0.44, 0.72]}}
  - {name: b5, type: position, frame: head, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.30, -0.40, 0.75]}}
  - {name: b6, type: position, frame: left_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.40, -0.36, 0.78]}}
  - {name: b7, type: position, frame: right_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.50, -0.32, 0.81]}}
  - {name: b8, type: position, frame: head, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.60, -0.28, 0.84]}}
  - {name: b9, type: position, frame: left_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.70, -0.24, 0.87]}}
  - {name: b10, type: position, frame: right_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.30, -0.20, 0.90]}}
  - {name: b11, type: position, frame: head, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.40, -0.16, 0.93]}}
  - {name: b12, type: position, frame: left_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.50, -0.12, 0.96]}}
  - {name: b13, type: position, frame: right_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.60, -0.08, 0.99]}}
  - {name: b14, type: position, frame: head, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.70, -0.04, 1.02]}}
  - {name: b15, type: position, frame: left_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.30, 0.00, 1.05]}}
  - {name: b16, type: position, frame: right_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.40, 0.04, 1.08]}}
  - {name: b17, type: position, frame: head, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.50, 0.08, 1.11]}}
  - {name: b18, type: position, frame: left_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.60, 0.12, 1.14]}}
  - {name: b19, type: position, frame: right_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.70, 0.16, 1.17]}}
  - {name: b20, type: position, frame: head, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.30, 0.20, 1.20]}}
  - {name: b21, type: position, frame: left_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.40, 0.24, 1.23]}}
  - {name: b22, type: position, frame: right_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.50, 0.28, 1.26]}}
  - {name: b23, type: position, frame: head, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.60, 0.32, 1.29]}}
  - {name: b24, type: position, frame: left_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.70, 0.36, 1.32]}}
  - {name: b25, type: position, frame: right_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.30, 0.40, 1.35]}}
  - {name: b26, type: position, frame: head, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.40, 0.44, 1.38]}}
  - {name: b27, type: position, frame: left_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.50, 0.48, 1.41]}}
  - {name: b28, type: position, frame: right_hand, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.60, 0.52, 1.44]}}
  - {name: b29, type: position, frame: head, priority: 0, gains: {frequency: 20.0, damping_ratio: 1.0}, target: {value: [0.70, 0.56, 1.47]}}
  - {name: posture, type: posture, priority: 1, target: hold}
