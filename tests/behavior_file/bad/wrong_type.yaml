name: wrong_type
duration: two seconds
behaviors:
  - name: hand
    type: position
    priority: 0
    frame: left_hand
