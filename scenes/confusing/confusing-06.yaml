version: 1
name: confusing-06
task: coordination
description: 'confusing case: the lemon next to a plum and a yellow tennis ball (round,
  similar size) in household clutter: target 64 % visible (camera pixels), border occupancy 0.81'
objects:
- name: target
  urdf: ../objects/014_lemon/model.urdf
  position: [0.49248, 0.0071, 0.02665]
  quaternion: [0.00868, -0.00775, -0.17157, 0.9851]
  target: true
- name: plum
  urdf: ../objects/018_plum/model.urdf
  position: [0.44057, -0.0297, 0.02356]
  quaternion: [-0.00945, 0.00164, 0.99907, 0.04192]
- name: tennis_ball
  urdf: ../objects/056_tennis_ball/model.urdf
  position: [0.5134, -0.04898, 0.03204]
  quaternion: [-0.00121, -0.0017, -0.3688, 0.9295]
- name: meat_can
  urdf: ../objects/010_potted_meat_can/model.urdf
  position: [0.55636, 0.02696, 0.04118]
  quaternion: [0.00185, -0.00249, 0.70054, 0.71361]
- name: airplane_part_c
  urdf: ../objects/072-c_toy_airplane/model.urdf
  position: [0.51392, 0.07396, 0.01495]
  quaternion: [0.69652, -0.16313, -0.03382, 0.69793]
- name: cube
  shape: cube
  size: [0.04, 0.04, 0.04]
  position: [0.44603, 0.0292, 0.02049]
  quaternion: [-3.0e-05, 2.0e-05, -0.15948, 0.9872]
- name: cuboid
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  position: [0.46395, 0.01441, 0.06425]
  quaternion: [-0.13135, -0.01407, 0.57339, 0.80856]
