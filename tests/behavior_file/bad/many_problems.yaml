# Every problem of a file is reported at once, in file order.
name: many_problems
duration: -1
rate: 1e5
behaviors:
  - name: hand
    type: position
    priority: 0
    frame: left_hand
    weight: .nan
  - name: 2nd
    type: com
    priority: 1
    colour: red
