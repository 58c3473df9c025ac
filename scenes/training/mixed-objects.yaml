version: 1
name: mixed-objects
task: search-and-grasp
description: blocks mixed with pybullet_data's random_urdfs objects as obstacles
generator:
  n_obstacles: 8
  n_targets: 2
  object_sets: ["pybullet_data:random_urdfs"]
