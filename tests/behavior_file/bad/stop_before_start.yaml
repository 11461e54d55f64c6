name: stop_before_start
duration: 2
behaviors:
  - {name: rest, type: posture, priority: 0, start: 1.5, stop: 1.0}
