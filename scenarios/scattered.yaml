name: scattered
description: The paper's future work, twelve obstacle cells scattered over a 10 x 10 grid, on and off the diagonal
grid: 10
start: [0.5, 0.5]
goal: [9.5, 9.5]
obstacles:
  - center: [1.5, 2.5]
  - center: [2.5, 0.5]
  - center: [2.5, 4.5]
  - center: [3.5, 2.5]
  - center: [4.5, 4.5]
  - center: [4.5, 7.5]
  - center: [5.5, 2.5]
  - center: [6.5, 5.5]
  - center: [6.5, 8.5]
  - center: [7.5, 3.5]
  - center: [8.5, 6.5]
  - center: [8.5, 8.5]
