name: two_obstacles
description: Paper Fig. 3 and Table 2, obstacle cells at (3.5, 3.5) and (5.5, 5.5)
grid: 10
start: [0.5, 0.5]
goal: [9.5, 9.5]
obstacles:
  - center: [3.5, 3.5]
  - center: [5.5, 5.5]
