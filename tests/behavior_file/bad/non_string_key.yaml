name: non_string_key
duration: 2
initial:
  joints:
    1: 0.5
behaviors:
  - {name: rest, type: posture, priority: 0}
