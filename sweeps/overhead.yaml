# The cost of a point beyond its run: forty points of 10 ms each (a compile and ten ticks), so
# that what the engine adds per point (sending it, scheduling it, the row back) shows.
sweep: ../behaviors/paper/elbow_oscillation.yaml
description: Forty 10 ms runs, to time what an engine adds per point.
parameters:
  - path: behaviors.left_elbow.gains.frequency
    range: {start: 2.0, stop: 4.0, count: 40}
  - path: duration
    values: [0.01]
metrics: [behaviors.left_elbow.rms_error]
