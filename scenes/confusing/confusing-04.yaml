version: 1
name: confusing-04
task: coordination
description: 'confusing case: target 29 % visible, border occupancy 0.49'
objects:
- name: target
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: red
  position: [0.5075, -0.0264, 0.021]
  orientation: [0.0, 0.0, -1.8087]
  target: true
- name: obstacle0
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.5546, -0.0052, 0.016]
  orientation: [0.0, 0.0, 1.9939]
- name: obstacle1
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.5393, 0.0207, 0.016]
  orientation: [0.0, 0.0, 0.9767]
- name: obstacle2
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: block
  position: [0.4573, -0.0104, 0.021]
  orientation: [0.0, 0.0, 2.8332]
- name: obstacle3
  shape: arch
  size: [0.1, 0.04, 0.05]
  color: block
  position: [0.4313, -0.0393, 0.026]
  orientation: [0.0, 0.0, 3.3095]
- name: obstacle4
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.5007, -0.0729, 0.026]
  orientation: [0.0, 0.0, 4.5681]
- name: obstacle5
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: block
  position: [0.5252, -0.0771, 0.016]
  orientation: [0.0, 0.0, 6.6188]
- name: obstacle6
  shape: cylinder
  size: [0.04, 0.04, 0.05]
  color: block
  position: [0.5406, -0.0577, 0.026]
  orientation: [0.0, 0.0, 7.097]
- name: on_top
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  color: block
  position: [0.53242, -0.028165, 0.065]
  orientation: [0.0, 0.0, 6.21186]
- name: same_colour
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  color: red
  position: [0.511, 0.1295, 0.016]
  orientation: [0.0, 0.0, 1.4553]
- name: same_shape
  shape: triangle
  size: [0.05, 0.05, 0.04]
  color: blue
  position: [0.4869, 0.1293, 0.021]
  orientation: [0.0, 0.0, 2.4617]
- name: textured
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  texture:
    kind: stripes
    colors: [red, white]
    scale: 6
    seed: 596
  position: [0.5414, 0.1232, 0.016]
  orientation: [0.0, 0.0, 2.6338]
