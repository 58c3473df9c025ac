version: 1
name: coordination-07
task: coordination
description: 'coordination case: target 50 % visible, border occupancy 0.49'
objects:
- name: target
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: yellow
  position: [0.4529, 0.0282, 0.016]
  orientation: [0.0, 0.0, -2.8967]
  target: true
- name: obstacle0
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.5034, 0.0501, 0.016]
  orientation: [0.0, 0.0, 0.4097]
- name: obstacle1
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.484, 0.071, 0.021]
  orientation: [0.0, 0.0, 2.5142]
- name: obstacle2
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.4441, 0.0861, 0.016]
  orientation: [0.0, 0.0, 1.7228]
- name: obstacle3
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.4022, 0.0107, 0.021]
  orientation: [0.0, 0.0, 3.4742]
- name: obstacle4
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.4317, -0.0179, 0.016]
  orientation: [0.0, 0.0, 5.8519]
- name: obstacle5
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.4721, -0.0127, 0.026]
  orientation: [0.0, 0.0, 6.7209]
- name: on_top
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.452455, 0.058212, 0.055]
  orientation: [0.0, 0.0, 1.586438]
