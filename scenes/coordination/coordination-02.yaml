version: 1
name: coordination-02
task: coordination
description: 'coordination case: target 88 % visible, border occupancy 0.45'
objects:
- name: target
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: green
  position: [0.5392, 0.0463, 0.021]
  orientation: [0.0, 0.0, -1.5987]
  target: true
- name: obstacle0
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.5812, 0.0546, 0.021]
  orientation: [0.0, 0.0, 1.7678]
- name: obstacle1
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.5603, 0.0821, 0.026]
  orientation: [0.0, 0.0, 2.6112]
- name: obstacle2
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.5326, 0.0925, 0.016]
  orientation: [0.0, 0.0, 3.283]
- name: obstacle3
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.5109, 0.0145, 0.021]
  orientation: [0.0, 0.0, 5.556]
- name: obstacle4
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.538, -0.0013, 0.021]
  orientation: [0.0, 0.0, 4.6877]
- name: obstacle5
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.5607, 0.0085, 0.026]
  orientation: [0.0, 0.0, 6.8003]
