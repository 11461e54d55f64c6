# YAML 1.1 would read 'yes' as true; in YAML 1.2 (and here) it is a string.
name: yaml11_boolean
duration: 2
behaviors:
  - name: knees
    type: posture
    priority: 0
    joints: [left_knee]
    target:
      waypoints:
        - {time: 1, value: [0.3]}
      relative: yes
