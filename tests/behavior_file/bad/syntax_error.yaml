name: syntax_error
duration: 2
behaviors:
  - name: hand
    type: position
   priority: 0
