version: 1
name: coordination-03
task: coordination
description: 'coordination case: target 86 % visible, border occupancy 0.62'
objects:
- name: target
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: red
  position: [0.5181, 0.0128, 0.026]
  orientation: [0.0, 0.0, -0.4432]
  target: true
- name: obstacle0
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.5599, 0.0154, 0.016]
  orientation: [0.0, 0.0, 1.6331]
- name: obstacle1
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.5569, 0.0602, 0.016]
  orientation: [0.0, 0.0, 0.8855]
- name: obstacle2
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.5092, 0.0622, 0.016]
  orientation: [0.0, 0.0, 1.7478]
- name: obstacle3
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.4743, 0.0148, 0.021]
  orientation: [0.0, 0.0, 4.6673]
- name: obstacle4
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.516, -0.0327, 0.021]
  orientation: [0.0, 0.0, 6.2367]
- name: on_top
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.50745, 0.029722, 0.08]
  orientation: [0.0, 0.0, 2.131224]
