# iosg train-dqn: the default schedule (the IOSG paper's stages 1-3), sized for 2 CPU cores.
# An iteration is one motion in the simulator followed by one TD update (a stage's `updates:` makes more).
similarity: tsn              # S from the depth segmenter + the shipped TSN (use oracle for the ablation)
segmenter: depth
gamma: 0.5                   # VPG / GTI discount
lr: 0.0005                   # Adam
batch_size: 4                # transitions per TD update (prioritised replay)
target_sync: 50              # iterations between target-network copies
stored_future: true          # next-state value computed once per transition (VPG), not in every update
replay_capacity: 1500
replay_alpha: 0.6
episode_motions: 10          # a training episode: at most 10 motions, or until the target is grasped
checkpoint_every: 250
keep_checkpoints: 2
dqn: {trunk: fcn}
coordinator:
  lr: 0.001
  batch_size: 32
  update_every: 10
  steps_per_update: 4
  min_samples: 32
  tau: 0.5                   # acting threshold in stage 3; the final tau comes from the ROC (iosg eval-roc)
stages:
  - name: stage1-3-obstacles     # random drops of 3 obstacles + 7 potential targets, epsilon-greedy
    kind: greedy
    iterations: 700
    scene: stage1-3-obstacles
    epsilon_start: 0.5
    epsilon_end: 0.2
    target_location: 0.4         # exploring: a random pixel where S sees the target (else one on any object)
    random_location: 0.2
  - name: stage1-8-obstacles     # then 8 obstacles
    kind: greedy
    iterations: 900
    scene: stage1-8-obstacles
    epsilon_start: 0.4
    epsilon_end: 0.1
    target_location: 0.3
    random_location: 0.2
  - name: stage2-grasp-only      # grasps only: coordinator data (features, m_t, labels); f_a learns
    kind: grasp-only
    iterations: 600
    scene: stage1-8-obstacles
    epsilon_start: 0.2
    epsilon_end: 0.1
    target_location: 0.3
    random_location: 0.1
    train_coordinator: true
  - name: stage3-coordinator     # the coordinator acts; DQN and f_a learn together
    kind: coordinator
    iterations: 800
    scene: stage1-8-obstacles
    epsilon_start: 0.1
    epsilon_end: 0.05
    target_location: 0.2
    random_location: 0.1
    train_coordinator: true
