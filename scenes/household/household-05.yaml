version: 1
name: household-05
task: coordination
description: 'household clutter: the marker lying between fruit, a tennis ball, a
  meat can and a toy part, a block over it: target 60 % visible (camera pixels), border occupancy
  0.61'
objects:
- name: target
  urdf: ../objects/040_large_marker/model.urdf
  position: [0.5404, 0.02564, 0.00957]
  quaternion: [-0.15886, -0.0135, 0.98559, -0.05652]
  target: true
- name: lemon
  urdf: ../objects/014_lemon/model.urdf
  position: [0.51438, -0.03424, 0.02654]
  quaternion: [-0.00305, -0.04341, -0.71514, 0.69762]
- name: plum
  urdf: ../objects/018_plum/model.urdf
  position: [0.58187, 0.00124, 0.02356]
  quaternion: [-0.00697, 0.00661, 0.81028, 0.58597]
- name: tennis_ball
  urdf: ../objects/056_tennis_ball/model.urdf
  position: [0.58911, 0.06294, 0.03204]
  quaternion: [-0.00265, -0.00121, 0.01844, 0.99983]
- name: meat_can
  urdf: ../objects/010_potted_meat_can/model.urdf
  position: [0.50361, 0.10536, 0.04118]
  quaternion: [0.00309, -0.00027, 0.99895, -0.04564]
- name: airplane_part_c
  urdf: ../objects/072-c_toy_airplane/model.urdf
  position: [0.47351, 0.03577, 0.01501]
  quaternion: [-0.0441, 0.71534, 0.61273, -0.33302]
- name: cuboid
  shape: cuboid
  size: [0.08, 0.04, 0.03]
  position: [0.53738, 0.01641, 0.04136]
  quaternion: [-0.36827, -0.03746, 0.92882, 0.01653]
