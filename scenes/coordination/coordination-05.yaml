version: 1
name: coordination-05
task: coordination
description: 'coordination case: target 50 % visible, border occupancy 0.59'
objects:
- name: target
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: green
  position: [0.451, -0.0348, 0.016]
  orientation: [0.0, 0.0, 1.4227]
  target: true
- name: obstacle0
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.497, -0.0276, 0.026]
  orientation: [0.0, 0.0, 1.7263]
- name: obstacle1
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.4587, 0.0152, 0.016]
  orientation: [0.0, 0.0, 2.9882]
- name: obstacle2
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.4232, 0.0029, 0.021]
  orientation: [0.0, 0.0, 3.7766]
- name: obstacle3
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.3891, -0.0077, 0.016]
  orientation: [0.0, 0.0, 2.7285]
- name: obstacle4
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.4189, -0.0675, 0.021]
  orientation: [0.0, 0.0, 3.936]
- name: obstacle5
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.4386, -0.0849, 0.016]
  orientation: [0.0, 0.0, 6.0398]
- name: obstacle6
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.4817, -0.0707, 0.026]
  orientation: [0.0, 0.0, 6.9906]
- name: on_top
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.444656, -0.064121, 0.055]
  orientation: [0.0, 0.0, 4.4991]
