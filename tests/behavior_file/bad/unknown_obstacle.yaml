name: unknown_obstacle
duration: 2
obstacles:
  - {name: table, shape: box, position: [0.5, 0, 0.4], size: [0.3, 0.5, 0.4]}
behaviors:
  - name: avoid
    type: obstacle
    priority: 0
    bodies: [left_hand]
    obstacles: [tabel]
    threshold: 0.05
