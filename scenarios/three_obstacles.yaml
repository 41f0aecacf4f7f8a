name: three_obstacles
description: Paper Fig. 4 and Table 3, obstacle cells at (3.5, 3.5), (5.5, 5.5) and (6.5, 6.5)
grid: 10
start: [0.5, 0.5]
goal: [9.5, 9.5]
obstacles:
  - center: [3.5, 3.5]
  - center: [5.5, 5.5]
  - center: [6.5, 6.5]
    size: [1, 1]
robot:
  clearance: 0.0
pso:
  particles: 100
  iterations: 300
  waypoints: 8
  c1: 1.49445
  c2: 1.49445
  gcpso: true
  seed: 0
