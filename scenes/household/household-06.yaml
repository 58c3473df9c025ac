version: 1
name: household-06
task: coordination
description: 'household clutter: a small toy airplane part (072-d) among fruit, a
  tennis ball and a meat can, a marker across it: target 75 % visible (camera pixels), border occupancy
  0.60'
objects:
- name: target
  urdf: ../objects/072-d_toy_airplane/model.urdf
  position: [0.50466, -0.01898, 0.01405]
  quaternion: [0.70655, -0.33941, -0.1887, 0.59159]
  target: true
- name: lemon
  urdf: ../objects/014_lemon/model.urdf
  position: [0.46768, 0.03267, 0.02664]
  quaternion: [0.01002, 0.00294, 0.76961, 0.63843]
- name: plum
  urdf: ../objects/018_plum/model.urdf
  position: [0.45588, -0.02198, 0.02356]
  quaternion: [0.00845, 0.00461, -0.79942, 0.6007]
- name: tennis_ball
  urdf: ../objects/056_tennis_ball/model.urdf
  position: [0.51113, -0.08191, 0.03208]
  quaternion: [0.00437, -0.00329, -0.21124, 0.97742]
- name: meat_can
  urdf: ../objects/010_potted_meat_can/model.urdf
  position: [0.57603, -0.02902, 0.04118]
  quaternion: [0.00301, 0.00075, 0.92747, -0.37388]
- name: cube
  shape: cube
  size: [0.04, 0.04, 0.04]
  position: [0.51914, 0.03114, 0.02049]
  quaternion: [2.0e-05, 1.0e-05, -0.00771, 0.99997]
- name: marker
  urdf: ../objects/040_large_marker/model.urdf
  position: [0.5043, -0.03809, 0.06064]
  quaternion: [0.05195, 0.14703, 0.93352, -0.32285]
