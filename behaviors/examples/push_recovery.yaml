# yaml-language-server: $schema=../../schema/behavior.schema.json
# Standing through a push, then back to the posture: a sequence that waits for the robot.
# - `brace` softens the posture so the body gives way to the push (the CoM behavior keeps the
#   balance) and waits for the push to be absorbed: a push has acted during the phase, is over,
#   and the capture point c + ċ/ω₀ has stayed at least 4 cm inside the support polygon for
#   0.3 s. If that never happens within 5 s, the timeout ends the run as failed (exit code 3).
# - `recover` stiffens the posture again towards the keyframe the robot started in, and ends
#   once the posture is within 0.02 rad of it.
name: push_recovery
description: Take a 40 N push backwards at the pelvis softly, wait until it is absorbed, recover.
robot: humanoid
base: floating
duration: 10.0
rate: 1000
initial:
  keyframe: stand
pushes:
  - body: pelvis_link
    force: [-40.0, 0.0, 0.0]  # [N], backwards
    start: 1.0                # [s]
    duration: 0.2             # [s]
behaviors:
  - name: balance
    type: com
    priority: 0
    gains: {frequency: 1.5, damping_ratio: 1.0}
    target: hold
  - name: posture
    type: posture
    priority: 1
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
phases:
  - name: brace
    change:
      - name: posture
        gains: {frequency: 0.5, damping_ratio: 1.0}
    until:
      - push_absorbed: {margin: 0.04, dwell: 0.3}   # [m], [s]
    timeout: {after: 5.0}
  - name: recover
    blend: 0.5
    change:
      - name: posture
        gains: {frequency: 1.0, damping_ratio: 1.0}
        target: {keyframe: stand}
    until:
      - error_below: {behavior: posture, tolerance: 0.02, dwell: 0.2}
    timeout: {after: 5.0}
