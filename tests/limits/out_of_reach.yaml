# A hand sent to a point 1.5 m ahead, out of the arm's reach, with the joint-limit barrier above
# and the posture below.
name: out_of_reach
robot: humanoid
base: fixed
duration: 3.0
rate: 1000
initial:
  keyframe: stand
behaviors:
  - name: joint_limits
    type: joint_limits
    priority: 0
  - name: reach
    type: position
    frame: left_hand
    priority: 1
    gains: {frequency: 3.0, damping_ratio: 1.0}
    target:
      value: [1.5, 0.25, 1.1]
  - name: posture
    type: posture
    priority: 2
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
