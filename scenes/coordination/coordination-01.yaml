version: 1
name: coordination-01
task: coordination
description: 'coordination case: target 91 % visible, border occupancy 0.58'
objects:
- name: target
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: violet
  position: [0.527, 0.0049, 0.021]
  orientation: [0.0, 0.0, -2.1322]
  target: true
- name: obstacle0
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.5692, 0.021, 0.026]
  orientation: [0.0, 0.0, 0.364]
- name: obstacle1
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.4944, 0.0453, 0.016]
  orientation: [0.0, 0.0, 3.8204]
- name: obstacle2
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.4787, 0.0014, 0.026]
  orientation: [0.0, 0.0, 3.2154]
- name: obstacle3
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.5096, -0.0377, 0.021]
  orientation: [0.0, 0.0, 5.8958]
- name: obstacle4
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.5623, -0.0262, 0.026]
  orientation: [0.0, 0.0, 7.1312]
