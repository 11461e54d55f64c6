name: wrong_target_size
duration: 2
behaviors:
  - name: hand
    type: position
    priority: 0
    frame: left_hand
    axes: xz
    target: {value: [0.3, 0.2, 1.0]}
