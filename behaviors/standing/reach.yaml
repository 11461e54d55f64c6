# yaml-language-server: $schema=../../schema/behavior.schema.json
# Reaching while standing: the centre of mass stays over the feet (priority 0) while the left
# hand reaches 15 cm forward and 15 cm up along minimum-jerk waypoints and back, and the right
# hand rises up to 10 cm and down again (1 - cos, so it starts at rest). The hands act in the
# null space of the balance and of the supports: the body's reaction to the arms' motion moves
# neither the CoM nor the feet.
name: reach
description: Both hands reach and track targets while the centre of mass is held over the feet.
robot: humanoid
base: floating
duration: 6.0
rate: 1000
initial:
  keyframe: stand
behaviors:
  - name: balance
    type: com
    axes: xy
    priority: 0
    target: hold
  - name: left_hand
    type: position
    frame: left_hand
    priority: 1
    gains: {frequency: 5.0, damping_ratio: 1.0}
    target:
      relative: true
      waypoints:
        - {time: 1.5, value: [0.15, 0.05, 0.15]}
        - {time: 3.0, value: [0.15, 0.05, 0.15]}
        - {time: 4.5, value: [0.0, 0.0, 0.0]}
  - name: right_hand
    type: position
    frame: right_hand
    priority: 1
    gains: {frequency: 5.0, damping_ratio: 1.0}
    target:
      sine: {amplitude: [0.0, 0.0, 0.05], frequency: 0.5, phase: -1.5707963}
  - name: posture
    type: posture
    priority: 2
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
