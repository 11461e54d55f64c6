# A posture driven into a 0.05 rad joint-limit margin: the elbow and a shoulder pulled past their
# ranges, a barrier above.
name: tight_margin
robot: humanoid
base: fixed
duration: 3.0
rate: 1000
initial:
  keyframe: stand
behaviors:
  - name: joint_limits
    type: joint_limits
    margin: 0.05
    priority: 0
  - name: posture
    type: posture
    priority: 1
    gains: {frequency: 2.0, damping_ratio: 1.0}
    target:
      offset: {left_elbow: -3.0, right_elbow: -3.0, left_shoulder_roll: 2.5, waist_pitch: 1.5, left_knee: 3.0}
