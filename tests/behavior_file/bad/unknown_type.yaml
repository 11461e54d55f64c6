name: unknown_type
duration: 2
behaviors:
  - name: hand
    type: postion
    priority: 0
