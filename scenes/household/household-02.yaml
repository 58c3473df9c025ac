version: 1
name: household-02
task: coordination
description: 'household clutter: the plum among a lemon, a tennis ball, a meat can,
  a marker and a toy part, a block over it: target 82 % visible (camera pixels), border occupancy
  0.55'
objects:
- name: target
  urdf: ../objects/018_plum/model.urdf
  position: [0.52241, -0.04065, 0.02366]
  quaternion: [-0.00877, 0.00142, 0.94741, -0.31991]
  target: true
- name: lemon
  urdf: ../objects/014_lemon/model.urdf
  position: [0.54608, 0.03067, 0.02673]
  quaternion: [-0.03415, -0.08237, 0.79786, 0.5962]
- name: airplane_part_d
  urdf: ../objects/072-d_toy_airplane/model.urdf
  position: [0.46636, -0.006, 0.01403]
  quaternion: [0.66996, 0.40485, 0.40107, 0.4758]
- name: meat_can
  urdf: ../objects/010_potted_meat_can/model.urdf
  position: [0.46193, -0.08836, 0.04118]
  quaternion: [-0.00019, -0.00309, 0.07104, 0.99747]
- name: tennis_ball
  urdf: ../objects/056_tennis_ball/model.urdf
  position: [0.5481, -0.09614, 0.03204]
  quaternion: [0.00194, -0.00218, 0.95042, -0.31096]
- name: marker
  urdf: ../objects/040_large_marker/model.urdf
  position: [0.56966, -0.01592, 0.00951]
  quaternion: [-0.03945, 0.04974, 0.59142, 0.80386]
- name: cuboid
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  position: [0.51854, 0.00407, 0.04707]
  quaternion: [0.07844, 0.8817, 0.37879, 0.27014]
