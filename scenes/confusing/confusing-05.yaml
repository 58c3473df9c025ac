version: 1
name: confusing-05
task: coordination
description: 'confusing case: the tennis ball next to a softball (the same yellow, another
  texture: red stitches, larger) and a golf ball (white, dimpled) in household clutter:
  target 69 % visible (camera pixels), border occupancy 0.64'
objects:
- name: target
  urdf: ../objects/056_tennis_ball/model.urdf
  position: [0.46183, 0.00149, 0.03205]
  quaternion: [-0.00063, -0.0024, 0.31203, 0.95007]
  target: true
- name: softball
  urdf: ../objects/054_softball/model.urdf
  position: [0.54048, 0.01618, 0.0456]
  quaternion: [0.00126, -0.00068, 0.78427, 0.62041]
- name: golf_ball
  urdf: ../objects/058_golf_ball/model.urdf
  position: [0.47469, 0.05409, 0.02076]
  quaternion: [-0.00383, -0.00081, 0.04449, 0.999]
- name: plum
  urdf: ../objects/018_plum/model.urdf
  position: [0.40786, 0.03036, 0.02362]
  quaternion: [-0.00391, 0.00284, 0.15896, 0.98727]
- name: meat_can
  urdf: ../objects/010_potted_meat_can/model.urdf
  position: [0.41146, -0.06509, 0.04118]
  quaternion: [-0.00263, -0.00151, -0.79958, 0.60055]
- name: cube
  shape: cube
  size: [0.04, 0.04, 0.04]
  position: [0.48512, -0.05516, 0.02049]
  quaternion: [0.0, 0.0, -0.05141, 0.99868]
- name: marker
  urdf: ../objects/040_large_marker/model.urdf
  position: [0.44837, 0.01527, 0.07164]
  quaternion: [0.30861, 0.11859, -0.64774, 0.68639]
