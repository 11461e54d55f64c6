# yaml-language-server: $schema=../../schema/behavior.schema.json
# Standing on both feet with a floating base: the feet are supports (zero acceleration, level
# above everything), the centre of mass is held over them, and a soft joint posture takes what is
# left. The base is unactuated: the controller turns the stack's generalized force into joint
# torques and the contact wrenches the feet must carry.
name: balance
description: Stand 10 s on both feet, centre of mass held over the support polygon.
robot: humanoid
base: floating
duration: 10.0
rate: 1000
initial:
  keyframe: stand
behaviors:
  - name: balance
    type: com
    priority: 0
    target: hold
  - name: posture
    type: posture
    priority: 1
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
