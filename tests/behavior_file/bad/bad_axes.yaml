name: bad_axes
duration: 2
behaviors:
  - name: balance
    type: com
    priority: 0
    axes: yx
