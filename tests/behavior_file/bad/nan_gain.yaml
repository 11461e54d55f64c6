name: nan_gain
duration: 2
behaviors:
  - name: hand
    type: position
    priority: 0
    frame: left_hand
    gains: {stiffness: .nan, damping: 10}
