name: duplicate_behavior_name
duration: 2
behaviors:
  - {name: hand, type: position, priority: 0, frame: left_hand}
  - {name: hand, type: position, priority: 1, frame: right_hand}
