name: enclosed
description: The goal sits in a closed box of obstacles; no path exists
grid: 10
start: [0.5, 0.5]
goal: [7.5, 7.5]
obstacles:
  - center: [7.5, 6.5]
    size: [3, 1]
  - center: [7.5, 8.5]
    size: [3, 1]
  - center: [6.5, 7.5]
  - center: [8.5, 7.5]
pso:
  iterations: 20
