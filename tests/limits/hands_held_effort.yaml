# Both hands held at priority 0 with only effort below: nothing but the bounds keeps the legs and
# the torso off their limits.
name: hands_held_effort
robot: humanoid
base: fixed
duration: 3.0
rate: 1000
initial:
  keyframe: stand
behaviors:
  - {name: left_hand, type: position, frame: left_hand, priority: 0, target: hold}
  - {name: right_hand, type: position, frame: right_hand, priority: 0, target: hold}
  - {name: effort, type: effort, priority: 1}
