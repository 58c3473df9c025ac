version: 1
name: exploration-01
task: exploration
description: 'exploration case: target hidden, 2 clusters'
objects:
- name: target
  shape: cuboid
  size: [0.024, 0.045, 0.024]
  color: yellow
  position: [0.4714, -0.0242, 0.013]
  orientation: [0.0, 0.0, -2.5641]
  target: true
- name: pillar0
  shape: cuboid
  size: [0.03, 0.07, 0.03]
  color: block
  position: [0.499, -0.0062, 0.016]
  orientation: [0.0, 0.0, -2.5641]
- name: pillar1
  shape: cuboid
  size: [0.03, 0.07, 0.03]
  color: block
  position: [0.4437, -0.0422, 0.016]
  orientation: [0.0, 0.0, -2.5641]
- name: roof
  shape: cuboid
  size: [0.1, 0.07, 0.012]
  color: block
  position: [0.471393, -0.024181, 0.038]
  orientation: [0.0, 0.0, -2.564068]
- name: cluster0
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.5893, -0.1249, 0.021]
  orientation: [0.0, 0.0, 1.744]
- name: cluster1
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.5396, -0.0915, 0.016]
  orientation: [0.0, 0.0, 3.2083]
- name: cluster2
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.5289, -0.1726, 0.026]
  orientation: [0.0, 0.0, 4.3832]
- name: cluster_core
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.5424, -0.1331, 0.021]
