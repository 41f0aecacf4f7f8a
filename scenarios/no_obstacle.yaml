name: no_obstacle
description: Paper Fig. 1, the 10 x 10 grid without obstacles
grid: 10
start: [0.5, 0.5]
goal: [9.5, 9.5]
obstacles: []
