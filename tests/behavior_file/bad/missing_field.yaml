name: missing_field
duration: 2
behaviors:
  - name: hand
    type: position
    priority: 0
