name: negative_gain
duration: 2
behaviors:
  - name: hand
    type: position
    priority: 0
    frame: left_hand
    gains:
      frequency: 2
      damping_ratio: -0.5
