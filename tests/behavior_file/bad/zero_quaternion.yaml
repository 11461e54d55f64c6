name: zero_quaternion
duration: 2
base: floating
initial:
  base_orientation: [0, 0, 0, 0]
behaviors:
  - {name: rest, type: posture, priority: 0}
