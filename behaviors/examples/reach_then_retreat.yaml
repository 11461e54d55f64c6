# yaml-language-server: $schema=../../schema/behavior.schema.json
# A sequence on a fixed base: reach until the hand is within 5 mm of the target, hold it there
# for half a second, then come back.
# - `behaviors` is the stack the sequence starts from; each phase changes the stack of the phase
#   listed before it (`remove`, `change`, `add`), and its new behaviors start at the phase's start
#   (a `hold` holds where the hand is then, waypoint times count from then).
# - A phase ends on the first of its `until` exits to hold and goes to its `then` (default: the
#   next phase; after the last, the sequence and the run end). A `timeout` is a failure: the run
#   reports it and exits with code 3, after its own branch (here: retreat anyway).
# - A transition fades the changed behaviors over the new phase's `blend` [s]: the torque stays
#   continuous.
name: reach_then_retreat
description: Reach a point in front, hold it, come back; each phase ends when the hand is there.
robot: humanoid
base: fixed
duration: 8.0          # [s], at the most: the run ends with the sequence
rate: 1000             # control rate [Hz]
initial:
  keyframe: stand
behaviors:
  - name: hand
    type: position
    frame: right_hand
    priority: 0
    gains: {frequency: 3.0, damping_ratio: 1.0}
    target: hold
  - name: posture
    type: posture
    priority: 1
    gains: {frequency: 1.0, damping_ratio: 1.0}
    target: hold
phases:
  - name: reach
    change:
      - name: hand
        target:
          waypoints:   # times from the phase's start [s]
            - {time: 1.2, value: [0.35, -0.20, 1.00]}
    until:
      - error_below: {behavior: hand, tolerance: 0.005, dwell: 0.1}   # [m], [s]
    timeout: {after: 3.0, then: retreat}
  - name: hold
    change:
      - name: hand
        target: hold   # where the hand is when the phase begins
    until:
      - elapsed: 0.5
  - name: retreat
    # The waypoints start where the hand is, at rest: the new command equals the old one at
    # the switch, so it needs no blend (a blend would follow a mix of the two references and
    # lag the new one by up to 6 mm).
    blend: 0.0
    change:
      - name: hand
        target:
          relative: true   # offsets from where the hand is at the phase's start
          waypoints:
            - {time: 1.0, value: [-0.15, 0.0, -0.10]}
    until:
      - error_below: {behavior: hand, tolerance: 0.002, dwell: 0.2}
      - speed_below: {behavior: hand, bound: 0.001, dwell: 0.5}
