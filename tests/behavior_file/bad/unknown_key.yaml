name: unknown_key
duration: 2
behaviors:
  - name: hand
    type: position
    priority: 0
    frame: left_hand
    traget: hold
