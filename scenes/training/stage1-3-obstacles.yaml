version: 1
name: stage1-3-obstacles
task: search-and-grasp
description: training stage 1 (IOSG); 3 obstacles and 7 potential targets dropped, toy blocks of 6 shapes in 8 colours; the first potential target is the target
generator:
  n_obstacles: 3
  n_targets: 7
  target_colors: [block, red, orange, yellow, green, blue, indigo, violet]
  obstacle_colors: [block, red, orange, yellow, green, blue, indigo, violet]
  region: [0.12, 0.12]
