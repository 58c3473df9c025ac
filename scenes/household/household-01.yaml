version: 1
name: household-01
task: coordination
description: 'household clutter: the lemon among a plum, a tennis ball, a meat can
  and a toy part, a marker across it: target 70 % visible (camera pixels), border occupancy 0.64'
objects:
- name: target
  urdf: ../objects/014_lemon/model.urdf
  position: [0.49831, 0.03683, 0.02671]
  quaternion: [0.0072, -0.00177, 0.89821, -0.4395]
  target: true
- name: plum
  urdf: ../objects/018_plum/model.urdf
  position: [0.551, 0.01736, 0.02356]
  quaternion: [0.00259, 0.00925, -0.13208, 0.99119]
- name: meat_can
  urdf: ../objects/010_potted_meat_can/model.urdf
  position: [0.5352, 0.09931, 0.0412]
  quaternion: [-0.00374, -0.003, -0.301, 0.95361]
- name: airplane_part_c
  urdf: ../objects/072-c_toy_airplane/model.urdf
  position: [0.46561, 0.08177, 0.01525]
  quaternion: [0.51757, -0.49102, -0.46877, 0.52084]
- name: tennis_ball
  urdf: ../objects/056_tennis_ball/model.urdf
  position: [0.43873, 0.02682, 0.03204]
  quaternion: [-0.0028, 0.00081, -0.63762, 0.77035]
- name: cube
  shape: cube
  size: [0.04, 0.04, 0.04]
  position: [0.49978, -0.01665, 0.02049]
  quaternion: [-0.0, -0.0, 0.99818, 0.06032]
- name: marker
  urdf: ../objects/040_large_marker/model.urdf
  position: [0.51845, 0.02806, 0.05712]
  quaternion: [0.2225, -0.52246, 0.0576, 0.8211]
