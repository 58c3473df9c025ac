version: 1
name: confusing-01
task: coordination
description: 'confusing case: target 41 % visible, border occupancy 0.76'
objects:
- name: target
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: orange
  position: [0.4503, -0.0316, 0.021]
  orientation: [0.0, 0.0, 0.5162]
  target: true
- name: obstacle0
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: block
  position: [0.4944, -0.0151, 0.021]
  orientation: [0.0, 0.0, 1.9279]
- name: obstacle1
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.4707, 0.0118, 0.026]
  orientation: [0.0, 0.0, 2.7009]
- name: obstacle2
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.4103, -0.0085, 0.026]
  orientation: [0.0, 0.0, 2.6173]
- name: obstacle3
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.3861, -0.0478, 0.016]
  orientation: [0.0, 0.0, 3.3899]
- name: obstacle4
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.4561, -0.0852, 0.016]
  orientation: [0.0, 0.0, 6.3918]
- name: on_top
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.469711, -0.04731, 0.065]
  orientation: [0.0, 0.0, 5.602786]
- name: same_colour
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: orange
  position: [0.3882, -0.0663, 0.016]
  orientation: [0.0, 0.0, 2.1209]
- name: same_shape
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: green
  position: [0.3721, 0.0233, 0.021]
  orientation: [0.0, 0.0, 1.1227]
- name: textured
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  texture:
    kind: checker
    colors: [orange, white]
    scale: 6
    seed: 253
  position: [0.5189, -0.1286, 0.016]
  orientation: [0.0, 0.0, 1.9815]
