name: big_grid
description: A 100 x 100 grid, start (0.5, 0.5) to goal (99.5, 99.5) as in the paper's larger search space, with blocks across the diagonal
grid: 100
start: [0.5, 0.5]
goal: [99.5, 99.5]
obstacles:
  - center: [20, 22]
    size: [16, 10]
  - center: [45, 45]
    size: [12, 24]
  - center: [62, 70]
    size: [20, 8]
  - center: [80, 80]
    size: [10, 10]
  - center: [33, 60]
    size: [8, 20]
  - center: [70, 35]
    size: [14, 14]
