name: waypoints_not_increasing
duration: 4
behaviors:
  - name: hand
    type: position
    priority: 0
    frame: left_hand
    target:
      waypoints:
        - {time: 1.0, value: [0.3, 0.2, 1.0]}
        - {time: 1.0, value: [0.4, 0.2, 1.0]}
