version: 1
name: blocks-10
task: search-and-grasp
description: training clutter like the prior work's (8 grey obstacles and 2 coloured potential targets dropped; the first is the target)
generator:
  n_obstacles: 8
  n_targets: 2
