name: rectangles
description: Non-unit rectangles of different shapes and a robot with clearance 0.25
grid: [16, 12]
start: [1.0, 1.0]
goal: [15.0, 11.0]
obstacles:
  - center: [4.0, 3.0]
    size: [3.0, 1.5]
  - center: [7.5, 6.5]
    size: [1.2, 7.0]
  - center: [11.0, 5.0]
    size: [4.5, 0.8]
  - center: [12.5, 9.5]
    size: [1.0, 2.5]
robot:
  clearance: 0.25
