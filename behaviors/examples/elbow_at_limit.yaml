# yaml-language-server: $schema=../../schema/behavior.schema.json
# A posture pushed against the joint-limit barrier. The left arm is asked to curl the elbow to
# -2.55 rad, inside the 0.2 rad margin of its -2.6 rad limit. The joint-limit barrier has the
# higher priority: from -2.4 rad on it owns the elbow's direction and the posture is shadowed
# there, so the elbow settles at the edge of the margin instead of at its target (the posture
# keeps a residual error of about 0.15 rad). A target beyond the limit itself, e.g. -2.7, is
# refused by `wbc check` with the joint's range.
name: elbow_at_limit
description: Left elbow driven towards its limit; the joint-limit barrier stops it at the margin.
robot: humanoid
base: fixed
duration: 3.0
rate: 1000
initial:
  keyframe: stand
behaviors:
  - name: limits
    type: joint_limits
    joints: [left_elbow]
    margin: 0.2          # [rad]: acts only this close to a limit
    priority: 0
    gains: {stiffness: 900, damping: 60}    # 4.8 Hz, critical: stiffer than what it stops
  - name: curl
    type: posture
    joints: [left_shoulder_pitch, left_elbow]
    priority: 1
    gains: {stiffness: 36, damping: 12}     # K_p [1/s^2], K_d [1/s]: 0.95 Hz, critical
    target:
      value: {left_shoulder_pitch: -0.4, left_elbow: -2.55}   # [rad], by joint name
  - name: rest           # every joint towards the "stand" keyframe, where the levels above let it
    type: posture
    priority: 2
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: {keyframe: stand}
