version: 1
name: coordination-08
task: coordination
description: 'coordination case: target 86 % visible, border occupancy 0.41'
objects:
- name: target
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: violet
  position: [0.5599, -0.024, 0.026]
  orientation: [0.0, 0.0, 0.8008]
  target: true
- name: obstacle0
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.605, -0.007, 0.021]
  orientation: [0.0, 0.0, 0.3613]
- name: obstacle1
  shape: arch
  size: [0.1, 0.04, 0.05]
  color: block
  position: [0.6046, 0.0347, 0.026]
  orientation: [0.0, 0.0, 0.9204]
- name: obstacle2
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.553, 0.0235, 0.021]
  orientation: [0.0, 0.0, 3.2845]
- name: obstacle3
  shape: arch
  size: [0.1, 0.04, 0.05]
  color: block
  position: [0.5176, -0.0299, 0.026]
  orientation: [0.0, 0.0, 4.851]
- name: obstacle4
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.5269, -0.0596, 0.016]
  orientation: [0.0, 0.0, 5.5354]
- name: obstacle5
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.5588, -0.0641, 0.026]
  orientation: [0.0, 0.0, 6.2578]
