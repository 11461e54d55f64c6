# Throughput of `wbc sweep`: twelve runs of about a second each (3 s of the elbow experiment,
# which runs near 3x real time), the elbow's gains varied so that no two runs are the same.
sweep: ../behaviors/paper/elbow_oscillation.yaml
description: Twelve ~1 s runs, to time the engines.
parameters:
  - path: behaviors.left_elbow.gains.frequency
    range: {start: 2.0, stop: 4.2, count: 12}
  - path: duration
    values: [3.0]
metrics: [behaviors.left_elbow.rms_error]
