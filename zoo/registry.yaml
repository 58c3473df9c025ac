# iosg model zoo: one entry per checkpoint (see README, "Using and publishing checkpoints").
# Each entry: name, kind (tsn | dqn | coordinator | high-level | bundle), description, files with their
# sha256, where it lives (shipped: a folder beside this file; hub: {repo_id, revision, subfolder}),
# license, the command that trained it, and the metrics it reached.
models:
  - name: tsn-default
    kind: tsn
    description: Target Similarity Network (ResNet-18 layout, width 16, crop-rgbd input, BCE + triplet), trained on CPU with the scanned YCB family, colour-removed and colour-neighbour episodes
    files:
      - {path: config.json, sha256: 0098a13dc8c490fb605763733013d6a49a2b2a5373fbe6cf09a45872a00c4cd8}
      - {path: model.safetensors, sha256: 97a7048736371a415f9323a55fa6cbc1411aa85c51dc1e759c41a9ba3368f9e9}
    shipped: tsn-default
    license: MIT
    command: iosg gen-data --out DATA --ycb ycb-train --workers 2 --seed 0 && iosg train-tsn --data DATA --run RUN --steps 6000 --seed 0 --threads 1 --colour-neighbours 0.6
    # 5-way 1-shot, 1000 episodes, seed 0 (iosg eval-tsn --split test --split novel --split test:ycb --split untextured
    # --split household-proxy); intervals: 95 % percentile bootstrap over target objects. The YCB test split and the
    # scene-level set were seen while choosing the recipe: development sets (see the model card).
    metrics:
      tsn_5way_test: 0.990
      tsn_5way_test_ci95: [0.982, 0.996]
      tsn_5way_novel: 0.976
      tsn_5way_novel_ci95: [0.961, 0.987]
      tsn_5way_test_ycb: 0.993
      tsn_5way_test_ycb_ci95: [0.984, 1.0]
      tsn_5way_untextured: 0.925
      tsn_5way_untextured_ci95: [0.860, 0.981]
      tsn_5way_household_proxy: 0.850
      tsn_5way_household_proxy_ci95: [0.652, 0.986]
      scene_top1_household_confusing: 0.967
      score_15_segments_ms: 6.7
  - name: tsn-blocks
    kind: tsn
    description: the previous default TSN, trained without scanned objects (the coordination bundle's numbers were measured with it)
    files:
      - {path: config.json, sha256: 0098a13dc8c490fb605763733013d6a49a2b2a5373fbe6cf09a45872a00c4cd8}
      - {path: model.safetensors, sha256: 960055e7204278bda376e36b1985f7c7521da883b70ff69a6a110400f782db7e}
    shipped: tsn-blocks
    license: MIT
    command: iosg gen-data --out DATA --workers 2 --seed 0 && iosg train-tsn --data DATA --run RUN --steps 4000 --seed 0
    # 5-way 1-shot, 1000 episodes, seed 0 (iosg eval-tsn --split test --split novel --split household-proxy);
    # intervals: 95 % percentile bootstrap over target objects. household_proxy: 8 pybullet_data objects picked
    # after earlier results, some sharing meshes / textures with the catalogue: a development proxy, not
    # held-out household objects (see the model card).
    metrics:
      tsn_5way_test: 0.981
      tsn_5way_test_ci95: [0.971, 0.990]
      tsn_5way_novel: 0.982
      tsn_5way_novel_ci95: [0.969, 0.992]
      tsn_5way_household_proxy: 0.902
      tsn_5way_household_proxy_ci95: [0.803, 0.986]
      score_15_segments_ms: 11.1
  - name: coordination-default
    kind: bundle
    description: push-grasp DQN + coordinator, gti-coordinator from train-dqn run dqn-warm2, iteration 1355
    files:
    - path: dqn/config.json
      sha256: b7f938d75caea742bc80fb0a5831afe9460e9034b9fe924f0c9908508af427f1
    - path: dqn/model.safetensors
      sha256: 1c2eb77e4e28c398f2b7a4c56048a169ea22f9619b50728f475536d6375f5438
    - path: coordinator/config.json
      sha256: a996903657d2416825c269d946fef981b3303908ca2286e9ae51d4e0906c589c
    - path: coordinator/model.safetensors
      sha256: f92deb303d26624879c21ae3b48307fea64acbb493231a6693c3361e694b79d3
    - path: gti-coordinator/config.json
      sha256: 8f05c6c6b57e87b4935ee97946b9c8375f4c85d03778f48a91b6011790f08d5b
    - path: gti-coordinator/model.safetensors
      sha256: 121084d124070ce388e993fc82805760fe63ecde23ff0376c7edecdccfdbd370
    license: MIT
    command: iosg train-dqn --run RUN --seed 0 --config train-config.yaml && iosg train-classifiers --kind coordinator
      --data RUN --out COORDINATORS --seed 0
    metrics:
      iteration: 1355
      episodes: 397
      stage: stage3-coordinator
      finished: true
      grasps: 781
      target_grasp_rate_last_200: 0.39
      coordinator_accuracy_last_200: 0.58
      median_iteration_seconds: 2.8441
      wall_hours: 1.486
      iosg_coordinator_val_auc: 0.808
      iosg_coordinator_tau: 0.0977
      gti_coordinator_val_auc: 0.7155
      gti_coordinator_tau: 0.3148
      coordinator_grasps: 1010
    shipped: coordination-default
