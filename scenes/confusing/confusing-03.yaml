version: 1
name: confusing-03
task: coordination
description: 'confusing case: target 90 % visible, border occupancy 0.41'
objects:
- name: target
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: violet
  position: [0.4477, -0.0101, 0.021]
  orientation: [0.0, 0.0, -1.6539]
  target: true
- name: obstacle0
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.4827, 0.0283, 0.021]
  orientation: [0.0, 0.0, 0.833]
- name: obstacle1
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.4465, 0.0355, 0.021]
  orientation: [0.0, 0.0, 3.1675]
- name: obstacle2
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.4074, 0.025, 0.021]
  orientation: [0.0, 0.0, 3.9957]
- name: obstacle3
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.4027, -0.0109, 0.026]
  orientation: [0.0, 0.0, 3.1583]
- name: obstacle4
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.4484, -0.0632, 0.016]
  orientation: [0.0, 0.0, 6.2954]
- name: same_colour
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: violet
  position: [0.3794, -0.0486, 0.016]
  orientation: [0.0, 0.0, 1.6417]
- name: same_shape
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: green
  position: [0.4329, -0.1114, 0.021]
  orientation: [0.0, 0.0, 1.6874]
- name: textured
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  texture:
    kind: stripes
    colors: [violet, white]
    scale: 6
    seed: 666
  position: [0.5927, -0.0911, 0.016]
  orientation: [0.0, 0.0, 0.9717]
