name: inf_weight
duration: 2
behaviors:
  - name: hand
    type: position
    priority: 0
    weight: .inf
    frame: left_hand
