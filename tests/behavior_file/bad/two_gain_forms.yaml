name: two_gain_forms
duration: 2
behaviors:
  - name: hand
    type: position
    priority: 0
    frame: left_hand
    gains: {stiffness: 100, damping: 20, frequency: 2}
