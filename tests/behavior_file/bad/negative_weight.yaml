name: negative_weight
duration: 2
behaviors:
  - name: hand
    type: position
    priority: 0
    weight: -1
    frame: left_hand
