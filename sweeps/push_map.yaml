# Push recovery of the humanoid standing at its `stand` keyframe (behaviors/standing/balance.yaml):
# a 0.1 s push at the pelvis from every direction (22.5° apart) and of growing force; does it
# stay up? The largest impulse survived per direction is what `wbc plot` draws as the boundary.
sweep: ../behaviors/standing/balance.yaml
description: Falls after a 0.1 s pelvis push, direction every 22.5° x force.
design: grid
parameters:
  - name: direction_deg
    range: {start: 0.0, stop: 337.5, count: 16}   # from +x (forwards) towards +y (left)
  - name: force_N
    range: {start: 50.0, stop: 400.0, count: 8}   # 5 to 40 N s over the 0.1 s
  - path: pushes.0.body
    values: [pelvis_link]
  - path: pushes.0.start
    values: [0.5]
  - path: pushes.0.duration
    values: [0.1]
  - path: duration
    values: [2.5]
derived:
  - path: pushes.0.force
    polar: {angle_deg: direction_deg, magnitude: force_N}
metrics:
  - fell
  - fell_at_s
  - pushes.0.max_body_displacement_m
  - supports.max_friction_ratio
