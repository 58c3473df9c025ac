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
    metrics:
      tsn_5way_test: 0.985
      tsn_5way_novel: 0.977
      tsn_5way_household_proxy: 0.872
      score_15_segments_ms: 11.1
