# yaml-language-server: $schema=../../schema/behavior.schema.json
# A wave: the raised right hand swings sideways while its orientation is held.
# - Only the y and z axes of the hand are controlled (`axes: yz`): the hand may drift forward or
#   back (x) wherever the posture below prefers.
# - The orientation is one level below the position: it is met in the freedom the position
#   leaves, so a conflict between the two would give way on the orientation, never on the wave.
# - The rest of the body holds its starting posture in what is left.
name: wave
description: Right hand raised, waving 16 cm side to side at 1 Hz with its orientation held.
robot: humanoid
base: fixed            # pelvis welded to the world
duration: 4.0          # [s]
rate: 1000             # control rate [Hz]
initial:
  keyframe: stand
  joints:              # arm out to the side, forearm up: the hand starts near shoulder height
    right_shoulder_roll: -1.3
    right_elbow: -1.5
behaviors:
  - name: wave
    type: position
    frame: right_hand
    axes: yz           # world axes, in the order x, y, z; x is left free
    priority: 0
    gains: {frequency: 4.0, damping_ratio: 1.0}   # natural frequency [Hz], critical damping
    target:
      # Per axis, x = x0 + a (sin(2 pi f t + phase) - sin(phase)): with phase pi/2 the hand
      # starts at rest. y sweeps 16 cm outwards and back at 1 Hz; z, twice as fast, dips 3 cm
      # mid-sweep, so the hand moves on an arc like a wiper. Velocity and acceleration of the
      # sine are fed forward: the hand follows it without lag.
      sine: {amplitude: [0.08, 0.015], frequency: [1.0, 2.0], phase: 1.5707963}
  - name: palm
    type: orientation
    frame: right_hand
    priority: 1
    gains: {frequency: 3.0, damping_ratio: 1.0}
    target: hold       # the orientation the hand has at the start
  - name: posture
    type: posture
    priority: 2
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
