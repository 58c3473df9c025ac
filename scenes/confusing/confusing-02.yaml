version: 1
name: confusing-02
task: coordination
description: 'confusing case: target 90 % visible, border occupancy 0.47'
objects:
- name: target
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: yellow
  position: [0.5329, -0.0128, 0.016]
  orientation: [0.0, 0.0, 0.1744]
  target: true
- name: obstacle0
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.57, 0.0151, 0.021]
  orientation: [0.0, 0.0, 2.2156]
- name: obstacle1
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.5215, 0.0312, 0.026]
  orientation: [0.0, 0.0, 3.3944]
- name: obstacle2
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.4799, 0.0287, 0.016]
  orientation: [0.0, 0.0, 2.4778]
- name: obstacle3
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.5048, -0.0644, 0.016]
  orientation: [0.0, 0.0, 4.2137]
- name: obstacle4
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.5624, -0.0509, 0.021]
  orientation: [0.0, 0.0, 5.3704]
- name: same_colour
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: yellow
  position: [0.4969, 0.13, 0.021]
  orientation: [0.0, 0.0, 1.7147]
- name: same_shape
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: green
  position: [0.3708, 0.0147, 0.016]
  orientation: [0.0, 0.0, 0.9537]
- name: textured
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  texture:
    kind: checker
    colors: [yellow, white]
    scale: 6
    seed: 549
  position: [0.4285, 0.1086, 0.016]
  orientation: [0.0, 0.0, 1.7472]
