version: 1
name: coordination-04
task: coordination
description: 'coordination case: target 62 % visible, border occupancy 0.54'
objects:
- name: target
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: green
  position: [0.4482, -0.0504, 0.026]
  orientation: [0.0, 0.0, 0.4798]
  target: true
- name: obstacle0
  shape: arch
  size: [0.1, 0.04, 0.05]
  color: block
  position: [0.4972, 0.0042, 0.026]
  orientation: [0.0, 0.0, 0.8394]
- name: obstacle1
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.4505, -0.008, 0.021]
  orientation: [0.0, 0.0, 3.0887]
- name: obstacle2
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.4106, -0.069, 0.026]
  orientation: [0.0, 0.0, 5.1709]
- name: obstacle3
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.4359, -0.0905, 0.016]
  orientation: [0.0, 0.0, 5.9861]
- name: obstacle4
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.4646, -0.0903, 0.026]
  orientation: [0.0, 0.0, 6.6743]
- name: on_top
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.465274, -0.060837, 0.08]
  orientation: [0.0, 0.0, 5.734558]
