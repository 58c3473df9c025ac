version: 1
name: exploration-02
task: exploration
description: 'exploration case: target hidden, 2 clusters'
objects:
- name: target
  shape: cuboid
  size: [0.024, 0.045, 0.024]
  color: violet
  position: [0.516, 0.0561, 0.013]
  orientation: [0.0, 0.0, -0.6809]
  target: true
- name: arch
  shape: arch
  size: [0.1, 0.05, 0.05]
  color: block
  position: [0.516, 0.0561, 0.026]
  orientation: [0.0, 0.0, -0.6809]
- name: cluster0
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.6217, 0.2025, 0.016]
  orientation: [0.0, 0.0, 1.0869]
- name: cluster1
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.5556, 0.1795, 0.021]
  orientation: [0.0, 0.0, 4.2236]
- name: cluster2
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.606, 0.1124, 0.021]
  orientation: [0.0, 0.0, 6.465]
- name: cluster_core
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.5978, 0.1571, 0.021]
