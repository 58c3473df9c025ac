version: 1
name: exploration-04
task: exploration
description: 'exploration case: target hidden, 2 clusters'
objects:
- name: target
  shape: cuboid
  size: [0.024, 0.045, 0.024]
  color: orange
  position: [0.5578, -0.0065, 0.013]
  orientation: [0.0, 0.0, -2.8336]
  target: true
- name: arch
  shape: arch
  size: [0.1, 0.05, 0.05]
  color: block
  position: [0.5578, -0.0065, 0.026]
  orientation: [0.0, 0.0, -2.8336]
- name: cluster0
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.6381, -0.1295, 0.016]
  orientation: [0.0, 0.0, 1.5921]
- name: cluster1
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.5694, -0.0919, 0.016]
  orientation: [0.0, 0.0, 3.7679]
- name: cluster2
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.5611, -0.1549, 0.026]
  orientation: [0.0, 0.0, 5.3098]
- name: cluster_core
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.5972, -0.1304, 0.021]
