# yaml-language-server: $schema=../../schema/behavior.schema.json
# A target the arm cannot reach: the left hand is sent to a point 1.5 m in front of the robot.
# The hand's command asks for at most its `max_speed` (1 m/s), so the hand approaches at that
# speed, stretches the arm towards the point and holds it there, as close as the arm allows (an
# error of about half a metre that stays put). The joint ranges, joint speeds and actuator torques
# are bounds under every behavior: while the stretched arm would need more than they allow, the
# controller gives way from the lowest level up (the posture first), and no joint leaves its range.
name: out_of_reach
description: Left hand sent 1.5 m ahead, out of reach; approached and held at the boundary.
robot: humanoid
base: fixed
duration: 3.0
rate: 1000
initial:
  keyframe: stand
behaviors:
  - name: joint_limits   # keeps joints away from their ends; the hard bound is beneath it
    type: joint_limits
    priority: 0
  - name: reach
    type: position
    frame: left_hand
    priority: 1
    gains: {frequency: 3.0, damping_ratio: 1.0}
    max_speed: 1.0       # [m/s], the default for a position
    target:
      value: [1.5, 0.25, 1.1]
  - name: posture
    type: posture
    priority: 2
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
