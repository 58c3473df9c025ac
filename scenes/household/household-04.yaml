version: 1
name: household-04
task: coordination
description: 'household clutter: the potted meat can among fruit, a tennis ball, a
  marker and a toy part, a block on its lid: target 57 % visible (camera pixels), border occupancy
  0.48'
objects:
- name: target
  urdf: ../objects/010_potted_meat_can/model.urdf
  position: [0.54203, 0.01031, 0.04118]
  quaternion: [0.00303, -0.00065, 0.99728, 0.0736]
  target: true
- name: tennis_ball
  urdf: ../objects/056_tennis_ball/model.urdf
  position: [0.61378, 0.04805, 0.03204]
  quaternion: [-0.00295, 7.0e-05, -0.4038, 0.91484]
- name: lemon
  urdf: ../objects/014_lemon/model.urdf
  position: [0.51511, 0.06658, 0.02644]
  quaternion: [0.04186, 0.0028, 0.96947, 0.24161]
- name: plum
  urdf: ../objects/018_plum/model.urdf
  position: [0.46445, 0.0108, 0.02359]
  quaternion: [-0.00318, 0.00578, 0.3399, 0.94044]
- name: airplane_part_d
  urdf: ../objects/072-d_toy_airplane/model.urdf
  position: [0.50918, -0.06152, 0.01422]
  quaternion: [0.12022, 0.77699, 0.60236, 0.13783]
- name: marker
  urdf: ../objects/040_large_marker/model.urdf
  position: [0.6186, -0.06095, 0.00951]
  quaternion: [-0.12093, -0.05785, 0.90516, -0.40337]
- name: cuboid
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  position: [0.50591, 0.00182, 0.09904]
  quaternion: [-0.00208, -0.00114, 0.00136, 1.0]
