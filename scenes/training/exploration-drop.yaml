version: 1
name: exploration-drop
task: exploration
description: dense drop in a small area, so the target is often buried (exploration training)
generator:
  n_obstacles: 12
  n_targets: 1
  region: [0.08, 0.08]
  drop_height: 0.2
