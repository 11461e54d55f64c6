# A 20 Hz sine of 30 cm, a hundred times faster than the arm can follow, from a straight
# elbow.
name: fast_sine
robot: humanoid
base: fixed
duration: 3.0
rate: 1000
initial:
  keyframe: stand
  joints: {left_elbow: 0.0}
behaviors:
  - name: joint_limits
    type: joint_limits
    priority: 0
  - name: wave
    type: position
    frame: left_hand
    priority: 1
    gains: {frequency: 10.0, damping_ratio: 1.0}
    target:
      sine: {amplitude: [0.0, 0.3, 0.3], frequency: 20.0}
  - name: posture
    type: posture
    priority: 2
    target: hold
