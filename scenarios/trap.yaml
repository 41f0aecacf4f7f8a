name: trap
description: A U-shaped trap open towards the start; the straight line to the goal runs into its pocket
grid: 12
start: [1.0, 6.0]
goal: [11.0, 6.0]
obstacles:
  - center: [7.5, 6.0]    # back of the U, across the straight line
    size: [1.0, 6.0]
  - center: [5.5, 8.5]    # upper arm
    size: [3.0, 1.0]
  - center: [5.5, 3.5]    # lower arm
    size: [3.0, 1.0]
