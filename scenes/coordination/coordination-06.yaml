version: 1
name: coordination-06
task: coordination
description: 'coordination case: target 91 % visible, border occupancy 0.40'
objects:
- name: target
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: violet
  position: [0.5068, -0.0092, 0.021]
  orientation: [0.0, 0.0, 2.2363]
  target: true
- name: obstacle0
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.564, 0.0216, 0.016]
  orientation: [0.0, 0.0, 0.494]
- name: obstacle1
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.5359, 0.0334, 0.021]
  orientation: [0.0, 0.0, 0.9721]
- name: obstacle2
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.4919, 0.0373, 0.021]
  orientation: [0.0, 0.0, 3.4502]
- name: obstacle3
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.4682, 0.0208, 0.026]
  orientation: [0.0, 0.0, 2.4811]
- name: obstacle4
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.4441, -0.0352, 0.016]
  orientation: [0.0, 0.0, 3.5348]
- name: obstacle5
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.5018, -0.0651, 0.016]
  orientation: [0.0, 0.0, 4.6228]
- name: obstacle6
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.547, -0.0441, 0.021]
  orientation: [0.0, 0.0, 5.569]
