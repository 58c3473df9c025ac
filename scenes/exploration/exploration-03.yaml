version: 1
name: exploration-03
task: exploration
description: 'exploration case: target hidden, 2 clusters'
objects:
- name: target
  shape: cuboid
  size: [0.024, 0.045, 0.024]
  color: red
  position: [0.4807, 0.0027, 0.013]
  orientation: [0.0, 0.0, -2.5089]
  target: true
- name: arch
  shape: arch
  size: [0.1, 0.05, 0.05]
  color: block
  position: [0.4807, 0.0027, 0.026]
  orientation: [0.0, 0.0, -2.5089]
- name: cluster0
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.566, -0.0411, 0.016]
  orientation: [0.0, 0.0, 1.4339]
- name: cluster1
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.5098, -0.1074, 0.016]
  orientation: [0.0, 0.0, 4.8232]
- name: cluster2
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.5668, -0.1469, 0.021]
  orientation: [0.0, 0.0, 6.4855]
- name: cluster_core
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.5576, -0.1021, 0.021]
