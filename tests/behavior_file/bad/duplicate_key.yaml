# The second 'weight' would silently win with plain PyYAML.
name: duplicate_key
duration: 2
behaviors:
  - name: hand
    type: position
    priority: 0
    frame: left_hand
    weight: 1.0
    weight: 5.0
