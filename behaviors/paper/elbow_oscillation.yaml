# yaml-language-server: $schema=../../schema/behavior.schema.json
# The paper's first experiment (Khatib et al. 2004, Figs. 5-6): the left hand is held still while
# the left elbow oscillates in the hand's posture space. The elbow is fully controllable there, so
# the dynamically consistent controller tracks it; eq. (28) barely moves it.
name: elbow_oscillation
description: Left hand held at its start; left elbow swings sideways 4 cm at 0.5 Hz.
robot: humanoid
base: fixed            # pelvis welded to the world, as in the paper's arm experiments
duration: 4.0          # [s]
rate: 1000             # control rate [Hz]
initial:
  keyframe: stand
  joints:
    left_elbow: -0.8   # a bent elbow leaves it room to swing
    left_shoulder_pitch: -0.3
behaviors:
  - name: left_hand     # task: the operational point stays where it starts
    type: position
    frame: left_hand
    priority: 0
    gains: {frequency: 3.0, damping_ratio: 1.0}
    target: hold
  - name: left_elbow    # posture behavior: a sine on the elbow's lateral coordinate
    type: position
    frame: left_elbow
    axes: xy
    priority: 1
    gains: {frequency: 3.0, damping_ratio: 1.0}
    target:
      sine: {amplitude: [0.0, 0.04], frequency: 0.5}
  - name: posture       # the remaining freedom holds the starting joint angles
    type: posture
    priority: 2
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
