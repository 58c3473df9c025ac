"""The coordinator: features and m_t, the two classifiers, their checkpoints, recorded data and training."""

import json
import math
import subprocess
import sys

import cv2
import numpy as np
import pytest
import torch

from iosg_cli.errors import IosgError
from iosg_cli.evaluation.roc import auc, roc_curve
from iosg_cli.models.coordinator import (CoordinatorModel, coordinator_features, estimated_target_mask,
                                         features_from_maps, grasp_crop, load_coordinator, save_coordinator)
from iosg_cli.tasks.features import border_occupancy
from iosg_cli.train.classifiers import ClassifierTrainConfig, stratified_split, train_coordinator
from iosg_cli.train.coordinator_data import CoordinatorRecorder, load_samples

# one thread: training on a shared machine stays fast (two threads wait on each other when cores are busy)


# ---- m_t and the five features ----------------------------------------------------------------------------------

def test_grasp_crop_is_centred_on_the_grasp_pixel():
    depth = np.arange(224 * 224, dtype=np.float32).reshape(224, 224) / 1e5
    for theta in (0.0, math.pi / 8, 3 * math.pi / 8, math.pi, 1.0):
        crop = grasp_crop(depth, 100, 120, theta)
        assert crop.shape == (61, 61) and crop.dtype == np.float32
        assert crop[30, 30] == pytest.approx(depth[100, 120], abs=1e-7)
    assert np.array_equal(grasp_crop(depth, 100, 120, 0.0), depth[70:131, 90:151])    # theta 0: the plain window


def test_grasp_crop_turns_the_closing_direction_onto_the_x_axis():
    i, j, theta = 112, 100, 3 * math.pi / 8
    c, s = math.cos(theta), math.sin(theta)
    depth = np.zeros((224, 224), np.float32)
    # a bar along the closing direction (cols += cos, rows += sin), a marker on its + end, one 90 degrees on
    cv2.line(depth, (round(j - 25 * c), round(i - 25 * s)), (round(j + 25 * c), round(i + 25 * s)), 0.05, 3)
    cv2.circle(depth, (round(j + 27 * c), round(i + 27 * s)), 2, 0.10, -1)
    cv2.circle(depth, (round(j - 20 * s), round(i + 20 * c)), 2, 0.08, -1)
    crop = grasp_crop(depth, i, j, theta)
    assert crop[30, 8:53].min() > 0.02                       # the bar lies along the crop's centre row
    assert crop[:25, 28:33].max() < 0.01 and crop[36:45, 28:33].max() < 0.01     # not along its column
    assert crop[29:32, 55:59].max() > 0.08 and crop[28:33, 1:6].max() <= 0.05     # + end to the right
    assert crop[48:53, 28:33].max() > 0.06 and crop[8:13, 28:33].max() < 0.01      # +90 degrees downward


def test_grasp_crop_is_zero_off_the_map():
    crop = grasp_crop(np.full((224, 224), 0.03, np.float32), 0, 0, 0.0)
    assert (crop[:30, :30] == 0).all() and (crop[30:, 30:] == pytest.approx(0.03))


def test_estimated_target_mask_picks_the_higher_similarity_blob():
    sim = np.zeros((100, 100), np.float32)
    sim[10:40, 10:40] = 0.6          # large, less similar
    sim[60:70, 60:70] = 0.9          # small, more similar
    sim[0, 99] = np.nan
    mask = estimated_target_mask(sim)
    assert mask.dtype == bool and mask.sum() == 100 and mask[60:70, 60:70].all()
    assert estimated_target_mask(sim, threshold=0.95).sum() == 0
    assert estimated_target_mask(sim, threshold=0.7).sum() == 100


def test_features_from_maps_use_the_estimated_mask():
    sim = np.zeros((120, 120), np.float32)
    sim[50:70, 50:70] = 0.9
    depth = np.full((120, 120), 0.05, np.float32)       # the target is surrounded by occupied pixels
    feats, mask = features_from_maps(1.5, 0.7, sim, depth, c_g=2)
    ring = cv2.dilate(mask.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (21, 21))).sum() - 400
    assert feats.dtype == np.float32 and feats.shape == (5,)
    assert feats[[0, 1, 4]].tolist() == [1.5, pytest.approx(0.7), 2.0]
    assert feats[2] == 1.0 and feats[3] == pytest.approx(ring / 400)
    depth[40:80, 40:50] = 0.0                               # one side cleared
    r_b, n_b = border_occupancy(mask, depth)
    assert features_from_maps(1.5, 0.7, sim, depth, 2)[0][2:4] == pytest.approx([r_b, n_b]) and r_b < 0.8
    with pytest.raises(ValueError, match="q_p"):
        coordinator_features(1.0, float("nan"), 0.0, 0.0, 0)


# ---- models -------------------------------------------------------------------------------------------------------

def test_forward_shapes_of_both_variants():
    fa, gti = CoordinatorModel(variant="iosg").eval(), CoordinatorModel(variant="gti").eval()
    f, m = torch.randn(3, 5), torch.rand(3, 1, 61, 61) * 0.1
    assert fa(f, m).shape == (3,) and gti(f).shape == (3,) and gti(f, m).shape == (3,)
    assert fa.trunk is not None and gti.trunk is None
    with pytest.raises(ValueError, match="needs the depth crops"):
        fa(f)
    with pytest.raises(ValueError, match="crops must have shape"):
        fa(f, torch.rand(3, 1, 41, 41))
    with pytest.raises(ValueError, match="features must have shape"):
        fa(torch.randn(3, 4), m)
    p = fa.confidence(f[0].numpy(), m[0, 0].numpy())
    with torch.no_grad():
        assert 0 < p < 1 and p == pytest.approx(float(torch.sigmoid(fa(f[:1], m[:1]))[0]), abs=1e-6)
        assert fa.predict(f.numpy(), m[:, 0].numpy()) == pytest.approx(torch.sigmoid(fa(f, m)).numpy(), abs=1e-6)
    fa.config.tau = p
    assert fa.decide(p) and not fa.decide(np.nextafter(p, 0))          # grasp iff p_c >= tau


def test_feature_normalisation_comes_from_the_config():
    a = CoordinatorModel(variant="gti", feature_mean=[1, 2, 3, 4, 5], feature_std=[2, 2, 2, 2, 2]).eval()
    b = CoordinatorModel(variant="gti").eval()
    b.load_state_dict(a.state_dict())
    f = torch.randn(4, 5)
    assert torch.allclose(a(f), b((f - torch.tensor([1.0, 2, 3, 4, 5])) / 2), atol=1e-6)
    with pytest.raises(ValueError, match="feature_std must be positive"):
        CoordinatorModel(feature_std=[1, 1, 0, 1, 1])
    with pytest.raises(ValueError, match="variant"):
        CoordinatorModel(variant="vpg")


def test_checkpoint_round_trip_through_load_checkpoint(tmp_path):
    torch.manual_seed(0)
    model = CoordinatorModel(variant="iosg", feature_mean=[0.5, 0.1, 0.2, 0.3, 1.0], tau=0.8)
    model.train()
    model(torch.randn(8, 5), torch.rand(8, 1, 61, 61))       # non-trivial batch-norm statistics
    model.eval()
    run = tmp_path / "run"
    save_coordinator(model, run / "checkpoints" / "00000007")
    (run / "checkpoints" / "last").write_text("00000007\n")
    config = json.loads((run / "checkpoints" / "00000007" / "config.json").read_text())
    assert config["type"] == "iosg-coordinator" and config["tau"] == 0.8 and config["feature_mean"][0] == 0.5
    for path in (run, run / "checkpoints" / "00000007"):
        loaded = load_coordinator(path, variant="iosg")
        f, m = np.random.default_rng(0).normal(size=5), np.random.default_rng(1).random((61, 61)) * 0.05
        assert loaded.confidence(f, m) == model.confidence(f, m)
        assert loaded.config == model.config
    with pytest.raises(IosgError, match="'iosg' coordinator, expected 'gti'"):
        load_coordinator(run, variant="gti")
    config["type"] = "tsn"
    (run / "checkpoints" / "00000007" / "config.json").write_text(json.dumps(config))
    with pytest.raises(IosgError, match="expected 'iosg-coordinator'"):
        load_coordinator(run)


def test_importing_the_model_leaves_pybullet_unimported():
    code = ("import sys, iosg_cli.models.coordinator, iosg_cli.train.coordinator_data, iosg_cli.evaluation.roc; "
            "assert 'pybullet' not in sys.modules, 'pybullet imported'")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


# ---- recorded data --------------------------------------------------------------------------------------------

def _record(rec, iterations, seed=0):
    rng = np.random.default_rng(seed)
    for it in iterations:
        rec.add(rng.normal(size=5), rng.random((61, 61)) * 0.05, int(it % 3 == 0), it)


def test_recorder_writes_parts_named_by_their_last_iteration(tmp_path):
    rec = CoordinatorRecorder(tmp_path)
    assert rec.flush() is None
    _record(rec, range(0, 10))
    assert rec.flush().name == "part-00000009.npz"
    _record(rec, range(12, 20), seed=1)
    assert rec.flush().name == "part-00000019.npz" and len(rec) == 0
    s = load_samples(tmp_path)
    assert s["features"].shape == (18, 5) and s["features"].dtype == np.float32
    assert s["crops"].shape == (18, 61, 61) and s["crops"].dtype == np.float16
    assert s["labels"].dtype == np.uint8 and s["labels"].tolist() == [int(i % 3 == 0) for i in [*range(10), *range(12, 20)]]
    assert s["iteration"].tolist() == [*range(10), *range(12, 20)]
    assert load_samples(tmp_path / "coordinator", up_to_iteration=14)["iteration"].tolist() == [*range(10), 12, 13, 14]
    with pytest.raises(ValueError, match="before the recorded ones"):
        rec.add(np.zeros(5), np.zeros((61, 61)), 1, 19)           # parts are never overwritten
    with pytest.raises(ValueError, match="label must be 0 or 1"):
        rec.add(np.zeros(5), np.zeros((61, 61)), 2, 30)
    with pytest.raises(ValueError, match="differs"):
        rec.add(np.zeros(5), np.zeros((61, 61)), 1, 30) or rec.add(np.zeros(5), np.zeros((41, 41)), 1, 31)


def test_a_resumed_recording_equals_an_uninterrupted_one(tmp_path):
    whole = CoordinatorRecorder(tmp_path / "whole")
    for chunk in (range(0, 10), range(10, 20), range(20, 30)):
        _record(whole, chunk, seed=chunk.start)
        whole.flush()
    cut = CoordinatorRecorder(tmp_path / "cut")
    for chunk in (range(0, 10), range(10, 20), range(20, 25)):      # the run dies after flushing part 24
        _record(cut, chunk, seed=chunk.start)                        # ... before the checkpoint at 24 was written
        cut.flush()
    folder = tmp_path / "cut" / "coordinator"
    resumed = CoordinatorRecorder(tmp_path / "cut", resume_iteration=19)   # back from the checkpoint at 19
    assert sorted(p.name for p in folder.iterdir()) == ["part-00000009.npz", "part-00000019.npz"]
    _record(resumed, range(20, 30), seed=20)
    resumed.flush()
    a, b = load_samples(tmp_path / "whole"), load_samples(tmp_path / "cut")
    assert all(np.array_equal(a[k], b[k]) for k in a)
    part_19 = (folder / "part-00000019.npz").read_bytes()
    CoordinatorRecorder(tmp_path / "cut", resume_iteration=14)      # a part reaching past the checkpoint is cut back
    assert sorted(p.name for p in folder.iterdir()) == ["part-00000009.npz", "part-00000014.npz"]
    assert load_samples(folder)["iteration"].tolist() == list(range(15))
    (folder / "part-00000019.npz").write_bytes(part_19)              # as if the cut died before removing the original
    with pytest.raises(IosgError, match="not after those of part-00000014.npz") as info:
        load_samples(folder)
    assert "part-00000019.npz" in str(info.value)
    CoordinatorRecorder(tmp_path / "cut", resume_iteration=14)      # resuming again finishes the cut
    assert load_samples(folder)["iteration"].tolist() == list(range(15))


def test_bad_recorded_data_is_refused_naming_the_file(tmp_path):
    with pytest.raises(IosgError, match="does not exist"):
        load_samples(tmp_path / "missing")
    (tmp_path / "coordinator").mkdir()
    with pytest.raises(IosgError, match="no recorded coordinator samples"):
        load_samples(tmp_path)
    rec = CoordinatorRecorder(tmp_path)
    _record(rec, range(5))
    part = rec.flush()
    part.write_bytes(part.read_bytes()[: part.stat().st_size // 2])
    with pytest.raises(IosgError, match="truncated or corrupt") as info:
        load_samples(tmp_path)
    assert str(part) in str(info.value) and "fix:" in str(info.value)
    np.savez(part, features=np.zeros((3, 4), np.float32), crops=np.zeros((3, 61, 61), np.float16),
             labels=np.zeros(3, np.uint8), iteration=np.arange(3))
    with pytest.raises(IosgError, match=r"features must be float \(N, 5\)"):
        load_samples(tmp_path)
    np.savez(part, features=np.zeros((3, 5), np.float32), crops=np.zeros((3, 61, 61), np.float16),
             labels=np.zeros(3, np.uint8))
    with pytest.raises(IosgError, match="lacks the array.*iteration"):
        load_samples(tmp_path)
    np.savez(part, features=np.zeros((3, 5), np.float32), crops=np.zeros((2, 61, 61), np.float16),
             labels=np.zeros(3, np.uint8), iteration=np.arange(3))
    with pytest.raises(IosgError, match="crops must be float"):
        load_samples(tmp_path)
    with pytest.raises(IosgError, match="no samples up to iteration"):
        np.savez(part, features=np.zeros((3, 5), np.float32), crops=np.zeros((3, 61, 61), np.float16),
                 labels=np.zeros(3, np.uint8), iteration=np.arange(3) + 10)
        load_samples(tmp_path, up_to_iteration=5)


# ---- training -------------------------------------------------------------------------------------------------

def feature_data(n, seed, shuffle=False):
    """Grasp success depends on q_g and r_b (a logistic model), the crops are noise."""
    rng = np.random.default_rng(seed)
    f = rng.normal(size=(n, 5)).astype(np.float32)
    f[:, 2], f[:, 4] = rng.uniform(0, 1, n), rng.integers(0, 4, n)
    y = (rng.random(n) < 1 / (1 + np.exp(-(4.0 * f[:, 0] - 3.0 * f[:, 2] + 1.0)))).astype(np.uint8)
    if shuffle:
        y = rng.permutation(y)
    crops = (rng.random((n, 61, 61)) * 0.02).astype(np.float16)
    return {"features": f, "crops": crops, "labels": y, "iteration": np.arange(n)}


def crop_data(n, seed):
    """Grasp success depends on m_t only: an object between the fingers, or off to one side."""
    rng = np.random.default_rng(seed)
    y = (rng.random(n) < 0.4).astype(np.uint8)
    crops = rng.random((n, 61, 61)).astype(np.float32) * 0.01
    for k in range(n):
        off = 0 if y[k] else int(rng.choice([-18, 18]))
        crops[k, 25 + off:36 + off, 22:39] += 0.04
    return {"features": rng.normal(size=(n, 5)).astype(np.float32), "crops": crops.astype(np.float16),
            "labels": y, "iteration": np.arange(n)}


def test_stratified_split_keeps_both_outcomes_in_proportion():
    labels = np.r_[np.ones(30), np.zeros(70)].astype(np.uint8)
    train, val = stratified_split(labels, 0.2, seed=0)
    assert len(np.intersect1d(train, val)) == 0 and len(train) + len(val) == 100
    assert labels[val].sum() == 6 and (labels[val] == 0).sum() == 14
    with pytest.raises(IosgError, match="only 1 successful grasp"):
        stratified_split(np.r_[1, np.zeros(20)], 0.2, seed=0)


def test_five_feature_training_learns_informative_features_and_not_shuffled_labels():
    cfg = ClassifierTrainConfig(epochs=8, batch_size=128, seed=0, val_fraction=0.3, threads=1)
    data = feature_data(1000, 0)
    model, m = train_coordinator(data, "gti", cfg)
    _, val = stratified_split(data["labels"], cfg.val_fraction, cfg.seed)
    f = data["features"][val]
    bayes = auc(*roc_curve(4.0 * f[:, 0] - 3.0 * f[:, 2], data["labels"][val])[:2])    # the true model's ranking
    assert m["val_samples"] == 300 and m["val_auc"] > bayes - 0.03 and bayes > 0.9
    assert model.config.tau == m["tau"] and 0 < m["tau"] < 1 and m["val_accuracy_at_tau"] > 0.8
    assert m["history"][-1]["loss"] < m["history"][0]["loss"]
    _, shuffled = train_coordinator(feature_data(1000, 0, shuffle=True), "gti", cfg)
    assert abs(shuffled["val_auc"] - 0.5) < 0.12


def test_f_a_learns_from_the_crop_where_the_five_features_cannot():
    data = crop_data(300, 0)
    cfg = ClassifierTrainConfig(epochs=12, batch_size=32, seed=0, val_fraction=0.3, threads=1)
    _, fa = train_coordinator(data, "iosg", cfg)
    _, gti = train_coordinator(data, "gti", cfg)
    assert fa["val_auc"] > 0.95 and gti["val_auc"] < 0.75


def test_training_is_deterministic_for_a_seed():
    data = crop_data(80, 1)
    cfg = ClassifierTrainConfig(epochs=2, batch_size=16, seed=3, threads=1)
    (a, ma), (b, mb) = train_coordinator(data, "iosg", cfg), train_coordinator(data, "iosg", cfg)
    assert all(torch.equal(a.state_dict()[k], b.state_dict()[k]) for k in a.state_dict())
    assert ma["history"] == mb["history"] and ma["tau"] == mb["tau"]
    _, mc = train_coordinator(data, "iosg", ClassifierTrainConfig(epochs=2, batch_size=16, seed=4, threads=1))
    assert mc["history"] != ma["history"]


def test_diverged_training_is_an_error_not_a_score():
    with pytest.raises(IosgError, match="diverged") as info:
        train_coordinator(feature_data(200, 0), "gti", ClassifierTrainConfig(epochs=2, lr=1e30, threads=1))
    assert "--lr" in str(info.value)
