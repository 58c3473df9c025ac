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
