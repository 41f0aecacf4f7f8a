name: one_obstacle
description: Paper Fig. 2 and Table 1, one obstacle cell at (3.5, 3.5)
grid: 10
start: [0.5, 0.5]
goal: [9.5, 9.5]
obstacles:
  - center: [3.5, 3.5]
