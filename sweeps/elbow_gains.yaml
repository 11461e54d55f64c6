# The paper's elbow experiment (behaviors/paper/elbow_oscillation.yaml) over the gains: the
# elbow's RMS tracking error against the natural frequency of its level (hand and elbow levels
# share the frequency), under both controllers.
sweep: ../behaviors/paper/elbow_oscillation.yaml
description: Elbow RMS error vs the gains' natural frequency, both controllers.
design: grid
parameters:
  - path: controller
    values: [dynamically_consistent, non_dynamically_consistent]
  - name: frequency
    range: {start: 1.0, stop: 20.0, count: 9, scale: log}   # [Hz]
derived:
  - path: behaviors.left_elbow.gains.frequency
    value: frequency
  - path: behaviors.left_hand.gains.frequency
    value: frequency
metrics:
  - behaviors.left_elbow.rms_error
  - behaviors.left_elbow.max_error
  - behaviors.left_hand.max_error
  - diverged
