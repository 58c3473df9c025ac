# iosg train-dqn: the default schedule (the IOSG paper's stages 1-3), sized for 2 CPU cores.
# An iteration is one motion in the simulator. Before it, motions are tried on the same state and undone
# (dense labels, `labels:`); after it, the learner makes the stage's `updates:` (each a TD batch from the
# replay + a batch of labelled tries with balanced outcomes; about 1 s on 2 cores: two per motion, so that
# each labelled try is fitted about twice). This config learns from the simulator's
# outcomes only (from scratch); --warm-start oracle adds the oracle's demonstrations (DQfD) and its tries.
similarity: tsn              # S from the depth segmenter + the shipped TSN (use oracle for the ablation)
segmenter: depth
gamma: 0.5                   # VPG / GTI discount
lr: 0.0005                   # Adam
batch_size: 4                # transitions per TD update (prioritised replay)
target_sync: 50              # iterations between target-network copies
stored_future: true          # next-state value computed once per transition (VPG), not in every update
change_pixels: 300           # VPG's change test: no future value for a motion that changed fewer pixels by 1 cm
grasp_symmetry: true         # a grasp at r is the same as at r + K/2 (parallel jaws)
replay_capacity: 2500
replay_alpha: 0.6
episode_motions: 8           # a training episode: at most 8 motions, or until the target is grasped
checkpoint_every: 250
keep_checkpoints: 2
dqn: {trunk: fcn}
labels:
  best_grasps: 3             # the model's best distinct grasps (hard negatives)
  target_grasps: 2           # random grasps where S sees the target
  object_grasps: 1           # random grasps on other objects
  pushes: 1                  # the model's best push
  batch_size: 8
  rotations: true            # augmentation: heightmaps turned in 360/K-degree steps, r shifted to match
  shift_px: 4
  scan_fraction: 0.15        # 15 % of the states (of stages with scan): a lattice of grasps over the target and its rim ...
  scan_stride_px: 4          # ... every 4th pixel (8 mm) ...
  scan_margin_px: 3
  scan_rotations: 4          # ... at 4 of the 8 jaw angles, drawn per pixel
  scan_batch: 2              # scanned states per update, each fitted at one rotation
validation:                  # eval-qmaps at every checkpoint, on generated scenes of the run's own
  scenes: [coordination-packed, stage1-8-obstacles]
  trials: 8
  tries: 4
  oracle_tries: 4
coordinator:
  lr: 0.001
  batch_size: 32
  update_every: 5
  steps_per_update: 4
  min_samples: 64
  tau: 0.5                   # acting threshold in stage 3; the final tau comes from the ROC (iosg eval-roc)
stages:
  - name: stage1-3-obstacles     # random drops of 3 obstacles + 7 potential targets, epsilon-greedy
    kind: greedy
    iterations: 200
    scene: stage1-3-obstacles
    epsilon_start: 0.5
    epsilon_end: 0.2
    target_location: 0.4         # exploring: a random pixel where S sees the target (else one on any object)
    random_location: 0.2
    updates: 2
    scan: false                  # targets lying alone: nearly every grasp holds, scans would teach little
  - name: stage1-packed          # 8 obstacles, and targets packed among blocks in contact
    kind: greedy
    iterations: 600
    scene: [stage1-8-obstacles, coordination-packed, confusing-packed]
    epsilon_start: 0.4
    epsilon_end: 0.1
    target_location: 0.3
    random_location: 0.2
    updates: 2
  - name: stage2-grasp-only      # grasps only: coordinator data (features, m_t, labels); f_a learns
    kind: grasp-only
    iterations: 200
    scene: [coordination-packed, stage1-8-obstacles, confusing-packed]
    epsilon_start: 0.2
    epsilon_end: 0.1
    target_location: 0.3
    random_location: 0.1
    train_coordinator: true
    updates: 2
  - name: stage3-coordinator     # the coordinator acts; DQN and f_a learn together
    kind: coordinator
    iterations: 600
    scene: [coordination-packed, confusing-packed, stage1-8-obstacles]
    epsilon_start: 0.1
    epsilon_end: 0.05
    target_location: 0.2
    random_location: 0.1
    train_coordinator: true
    updates: 2
