stages:
- name: warm-start-oracle
  kind: oracle
  iterations: 250
  scene: stage1-8-obstacles
  epsilon_start: 0.0
  epsilon_end: 0.0
  random_location: 0.0
  target_location: 0.0
  train_coordinator: false
  learn_dqn: true
  updates: 4
- name: stage1-8-obstacles
  kind: greedy
  iterations: 300
  scene: stage1-8-obstacles
  epsilon_start: 0.2
  epsilon_end: 0.1
  random_location: 0.1
  target_location: 0.3
  train_coordinator: false
  learn_dqn: true
  updates: 2
- name: stage2-grasp-only
  kind: grasp-only
  iterations: 300
  scene: stage1-8-obstacles
  epsilon_start: 0.15
  epsilon_end: 0.05
  random_location: 0.1
  target_location: 0.3
  train_coordinator: true
  learn_dqn: true
  updates: 2
- name: stage3-coordinator
  kind: coordinator
  iterations: 500
  scene: stage1-8-obstacles
  epsilon_start: 0.1
  epsilon_end: 0.05
  random_location: 0.1
  target_location: 0.2
  train_coordinator: true
  learn_dqn: true
  updates: 2
dqn:
  trunk: fcn
gamma: 0.5
lr: 0.0005
batch_size: 4
target_sync: 50
replay_capacity: 2500
replay_alpha: 0.6
grasp_symmetry: true
episode_motions: 10
checkpoint_every: 150
keep_checkpoints: 2
similarity: tsn
segmenter: depth
similarity_model: null
coordinator:
  lr: 0.001
  batch_size: 32
  update_every: 10
  steps_per_update: 4
  min_samples: 32
  tau: 0.5
