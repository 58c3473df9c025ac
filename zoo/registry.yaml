# iosg model zoo: one entry per checkpoint (see README, "Using and publishing checkpoints").
# Each entry: name, kind (tsn | dqn | coordinator | high-level | bundle), description, files with their
# sha256, where it lives (shipped: a folder beside this file; hub: {repo_id, revision, subfolder}),
# license, the command that trained it, and the metrics it reached.
models:
  - name: tsn-default
    kind: tsn
    description: Target Similarity Network (ResNet-18 layout, width 16, crop-rgbd input, BCE + triplet), trained on CPU
    files:
      - {path: config.json, sha256: 0098a13dc8c490fb605763733013d6a49a2b2a5373fbe6cf09a45872a00c4cd8}
      - {path: model.safetensors, sha256: 960055e7204278bda376e36b1985f7c7521da883b70ff69a6a110400f782db7e}
    shipped: tsn-default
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
    description: push-grasp DQN + coordinator, gti-coordinator from train-dqn run dqn-default, iteration 1521
    files:
    - path: dqn/config.json
      sha256: b7f938d75caea742bc80fb0a5831afe9460e9034b9fe924f0c9908508af427f1
    - path: dqn/model.safetensors
      sha256: f0c20ee7d9c0d491cc45fae7a4bdff4304efc0bd4fad4c86c4d1747a6f73178b
    - path: coordinator/config.json
      sha256: 5df3aee8071cd9d30b562328f972df3851fbc5118902804c6daabe40df7e9f2a
    - path: coordinator/model.safetensors
      sha256: d9306410223d0be26d5f2c04c1771af1ae2af8782567ec96cc370b21ab0feb05
    - path: gti-coordinator/config.json
      sha256: 4a441a5c2b4f6b97f6190e72c9bbdf740da1758f2aeeed6cc280599734d64435
    - path: gti-coordinator/model.safetensors
      sha256: 81eb2fab1b826b028cf1c08c44c8cb9de326d07492458ab7638e9c9dfa7060fb
    license: MIT
    command: iosg train-dqn --run RUN --seed 0 && iosg train-classifiers --kind coordinator --data RUN --out COORDINATORS
      --seed 0
    metrics:
      iteration: 1521
      iosg_coordinator_val_auc: 0.8109
      iosg_coordinator_tau: 0.0592
      gti_coordinator_val_auc: 0.6744
      gti_coordinator_tau: 0.1858
      coordinator_grasps: 1260
    shipped: coordination-default
