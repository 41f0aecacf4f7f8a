name: narrow_gap
description: A wall across the world with one gap, 0.6 wide, near its far end, far from the straight line
grid: [20, 10]
start: [1.5, 5.0]
goal: [18.5, 5.0]
obstacles:
  - center: [10.0, 4.7]
    size: [1.0, 9.4]
pso:
  waypoints: 8
