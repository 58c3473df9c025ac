version: 1
name: household-03
task: coordination
description: 'household clutter: the tennis ball between a meat can, a lemon, a plum
  and a toy part, a marker on it: target 76 % visible (camera pixels), border occupancy 0.68'
objects:
- name: target
  urdf: ../objects/056_tennis_ball/model.urdf
  position: [0.49121, -0.01029, 0.03205]
  quaternion: [-5.0e-05, -0.00313, 0.95841, 0.28538]
  target: true
- name: meat_can
  urdf: ../objects/010_potted_meat_can/model.urdf
  position: [0.42005, 0.02773, 0.04118]
  quaternion: [0.00232, -0.00206, 0.83201, 0.55475]
- name: lemon
  urdf: ../objects/014_lemon/model.urdf
  position: [0.44288, -0.05228, 0.02674]
  quaternion: [0.02642, 0.01507, -0.69706, 0.71637]
- name: plum
  urdf: ../objects/018_plum/model.urdf
  position: [0.51222, -0.06795, 0.02356]
  quaternion: [0.0057, 0.00774, -0.47415, 0.88039]
- name: airplane_part_e
  urdf: ../objects/072-e_toy_airplane/model.urdf
  position: [0.54126, -0.00423, 0.01379]
  quaternion: [0.74391, 0.15752, 0.15226, 0.63135]
- name: half_cylinder
  shape: half_cylinder
  size: [0.06, 0.05, 0.03]
  position: [0.50654, 0.05215, 0.01549]
  quaternion: [0.00023, 2.0e-05, 0.37028, 0.92892]
- name: marker
  urdf: ../objects/040_large_marker/model.urdf
  position: [0.46625, -0.02082, 0.06717]
  quaternion: [0.03408, -0.42009, -0.14747, 0.89477]
