version: 1
name: blocks-coloured-12
task: search-and-grasp
description: 12 blocks of every colour (confusing distractors), 3 potential targets
generator:
  n_obstacles: 9
  n_targets: 3
  obstacle_colors: [block, red, orange, yellow, green, blue, indigo, violet]
