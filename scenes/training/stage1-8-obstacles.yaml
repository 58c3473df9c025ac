version: 1
name: stage1-8-obstacles
task: search-and-grasp
description: training stages 1-3 (IOSG); 8 grey obstacles and 7 potential targets dropped (toy blocks, 6 shapes in 8 colours); the first potential target is the target
generator:
  n_obstacles: 8
  n_targets: 7
  target_colors: [block, red, orange, yellow, green, blue, indigo, violet]
  region: [0.12, 0.12]
