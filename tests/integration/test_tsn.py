"""gen-data on a tiny config, the TSN's shapes, training, checkpoints and resume; output folders that are
someone else's, or runs resumed with other settings, are refused."""

import json
import os
import shutil
import socket
import subprocess
import sys

import numpy as np
import pytest
import torch

from iosg_cli.data.dataset import load_index, load_split
from iosg_cli.errors import IosgError
from iosg_cli.models.tsn import TSN, load_tsn, save_tsn
from iosg_cli.train.tsn import TSNTrainConfig, config_from_options, episode, loss_terms, train_tsn

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.runs import held_lock, tree  # noqa: E402


def iosg(*args):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("data")
    res = iosg("gen-data", "--out", str(out), "--limit", "24", "--views", "3", "--refs", "2", "--random-urdfs", "0",
               "--novel", "0", "--workers", "2", "--seed", "1")
    assert res.returncode == 0, res.stderr
    return out


def test_gen_data_writes_the_documented_files_with_splits_by_object(tiny_data):
    index = load_index(tiny_data)
    assert index["version"] == 1 and index["config"]["views_per_object"] == 3
    objects = [e for e in index["objects"] if e["views"]]
    assert len(objects) >= 20
    ids = [e["id"] for e in objects]
    assert len(ids) == len(set(ids))                         # every object in exactly one split
    assert {"train", "val", "test"} >= {e["split"] for e in objects}
    for e in objects:
        with np.load(tiny_data / e["file"]) as data:
            assert data["views_rgb"].shape == (e["views"], 32, 32, 3) and data["views_rgb"].dtype == np.uint8
            assert data["views_depth"].shape == (e["views"], 32, 32)
            assert data["refs_mask"].shape == (e["refs"], 32, 32) and data["refs_mask"].any()
            assert json.loads(str(data["meta"]))["id"] == e["id"]
    # resumable: a second run makes nothing again
    before = {p.name: p.stat().st_mtime_ns for p in (tiny_data / "objects").iterdir()}
    assert iosg("gen-data", "--out", str(tiny_data), "--limit", "24", "--views", "3", "--refs", "2",
                "--random-urdfs", "0", "--novel", "0", "--seed", "1").returncode == 0
    assert {p.name: p.stat().st_mtime_ns for p in (tiny_data / "objects").iterdir()} == before


@pytest.mark.parametrize("mode, channels", [("crop-rgbd", 4), ("rgbd", 4), ("rgb", 3)])
def test_tsn_shapes(mode, channels):
    model = TSN(**config_from_options(input_mode=mode, width=8).to_dict())
    x = torch.rand(5, channels, 32, 32)
    emb = model.embed(x)
    assert emb.shape == (5, 128)
    assert torch.allclose(emb.norm(dim=1), torch.ones(5), atol=1e-5)
    assert model(x[:1], x).shape == (5,)
    assert TSN(arch="resnet50", width=8).embed(torch.rand(2, 4, 32, 32)).shape == (2, 128)


def test_loss_decreases_on_a_tiny_dataset(tiny_data):
    torch.manual_seed(0)
    train = load_split(tiny_data, "train")
    model = TSN(width=8)
    cfg = TSNTrainConfig(objects_per_episode=6, views_per_object=3)
    opt = torch.optim.Adam(model.parameters(), lr=5e-4)
    rng = np.random.default_rng(0)
    views, refs, labels = episode(train, cfg, rng, "crop-rgbd")
    losses = []
    for _ in range(25):
        loss = sum(loss_terms(model, views, refs, labels, cfg, "both").values())
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.7 * losses[0]


def test_checkpoint_round_trip_is_bit_exact(tmp_path):
    model = TSN(width=8, input_mode="rgbd").eval()
    save_tsn(model, tmp_path / "ckpt")
    config = json.loads((tmp_path / "ckpt" / "config.json").read_text())
    assert config["type"] == "tsn" and config["input_mode"] == "rgbd"
    loaded = load_tsn(tmp_path / "ckpt")
    for (k, a), (_, b) in zip(model.state_dict().items(), loaded.state_dict().items()):
        assert torch.equal(a, b), k
    x = torch.rand(3, 4, 32, 32)
    with torch.no_grad():
        assert torch.equal(model.embed(x), loaded.embed(x))


def test_corrupted_checkpoints_are_refused(tmp_path):
    model = TSN(width=8)
    folder = save_tsn(model, tmp_path / "good")
    weights = folder / "model.safetensors"
    truncated = tmp_path / "truncated"
    save_tsn(model, truncated)
    data = (truncated / "model.safetensors").read_bytes()
    (truncated / "model.safetensors").write_bytes(data[: len(data) // 2])
    with pytest.raises(IosgError, match="corrupted or truncated") as info:
        load_tsn(truncated)
    assert "model.safetensors" in str(info.value)
    wrong = tmp_path / "wrong"
    save_tsn(TSN(width=16), wrong)
    (wrong / "config.json").write_text((folder / "config.json").read_text())   # config says width 8
    with pytest.raises(IosgError, match="do not fit") as info:
        load_tsn(wrong)
    assert "size mismatch" in str(info.value)
    pickled = tmp_path / "pickled"
    pickled.mkdir()
    torch.save(model.state_dict(), pickled / "pytorch_model.bin")
    with pytest.raises(IosgError, match="pickle"):
        load_tsn(pickled)
    with pytest.raises(IosgError, match="pickle"):
        load_tsn(pickled / "pytorch_model.bin")
    other = tmp_path / "other"
    save_tsn(model, other)
    cfg = json.loads((other / "config.json").read_text())
    cfg["type"] = "dqn"
    (other / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(IosgError, match="expected 'tsn'"):
        load_tsn(other)
    assert weights.exists()


def test_resume_continues_at_the_same_step_and_matches_an_uninterrupted_run(tiny_data, tmp_path):
    mcfg = config_from_options(width=8)
    kw = dict(objects_per_episode=6, views_per_object=2, val_episodes=20, threads=1)
    straight = train_tsn(tiny_data, tmp_path / "a", mcfg, TSNTrainConfig(steps=6, checkpoint_every=3, val_every=3, **kw))
    train_tsn(tiny_data, tmp_path / "b", mcfg, TSNTrainConfig(steps=3, checkpoint_every=3, val_every=3, **kw))
    assert (tmp_path / "b" / "checkpoints" / "last").read_text().strip() == "00000003"
    resumed = train_tsn(tiny_data, tmp_path / "b", mcfg, TSNTrainConfig(steps=6, checkpoint_every=3, val_every=3, **kw))
    assert [h["step"] for h in resumed["history"]] == list(range(1, 7))
    assert [h["loss"] for h in resumed["history"]] == [h["loss"] for h in straight["history"]]
    a = load_tsn(tmp_path / "a" / "checkpoints" / "00000006")
    b = load_tsn(tmp_path / "b" / "checkpoints" / "00000006")
    for (k, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items()):
        assert torch.equal(x, y), k


def test_train_and_eval_tsn_through_the_cli(tiny_data, tmp_path):
    run = tmp_path / "run"
    res = iosg("train-tsn", "--data", str(tiny_data), "--run", str(run), "--steps", "4", "--width", "8",
               "--objects-per-episode", "5", "--checkpoint-every", "2")
    assert res.returncode == 0, res.stderr
    assert (run / "training_curve.png").exists()
    out = tmp_path / "eval.json"
    res = iosg("eval-tsn", "--data", str(tiny_data), "--model", str(run / "checkpoints" / "00000004"),
               "--split", "train", "--ways", "3", "--episodes", "30", "--out", str(out))
    assert res.returncode == 0, res.stderr
    result = json.loads(out.read_text())["results"][0]
    assert result["split"] == "train" and result["ways"] == 3 and result["episodes"] == 30
    assert result["ci95_low"] - 1e-9 <= result["accuracy"] <= result["ci95_high"] + 1e-9
    assert sum(p["episodes"] for p in result["per_object"]) == 30 and result["target_objects"] == len(result["per_object"])
    res = iosg("eval-tsn", "--data", str(tiny_data), "--model", str(run), "--split", "novel")
    assert res.returncode == 2 and "fix:" in res.stderr


def test_eval_tsn_selects_a_family_lists_worst_objects_and_trains_leaving_a_source_out(tiny_data, tmp_path):
    families = {e["family"] for e in load_index(tiny_data)["objects"] if e["split"] == "train" and e["views"]}
    assert "blocks" in families
    run = tmp_path / "run"
    res = iosg("train-tsn", "--data", str(tiny_data), "--run", str(run), "--steps", "2", "--width", "8",
               "--objects-per-episode", "4", "--checkpoint-every", "2", "--leave-out", "blocks-extra")
    assert res.returncode == 0, res.stderr
    state = json.loads((run / "checkpoints" / "00000002" / "trainer_state.json").read_text())
    assert state["train_config"]["leave_out"] == ["blocks-extra"]
    sources = [a for f in families if f != "blocks-extra" for a in ("--leave-out", f)]
    res = iosg("train-tsn", "--data", str(tiny_data), "--run", str(tmp_path / "none"), "--steps", "2",
               *sources)                         # 'blocks' also drops 'blocks-extra': nothing is left
    assert res.returncode == 2 and "leaves 0 training object" in res.stderr
    out = tmp_path / "eval.json"
    res = iosg("eval-tsn", "--data", str(tiny_data), "--model", str(run), "--split", "train:blocks", "--ways", "3",
               "--episodes", "30", "--worst", "2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    row = json.loads(out.read_text())["results"][0]
    assert row["split"] == "train:blocks" and len(row["worst_objects"]) == 2
    ordered = sorted(o["accuracy"] for o in row["per_object"])
    assert [o["accuracy"] for o in row["worst_objects"]] == ordered[:2]
    assert "lowest accuracy" in res.stdout
    res = iosg("eval-tsn", "--data", str(tiny_data), "--model", str(run), "--split", "train:ycb", "--out", str(out))
    assert res.returncode == 2 and "train:blocks" in res.stderr


def _filled_checkpoint(folder, value):
    """A real checkpoint, written by save_tsn, whose weights and batch-norm statistics all equal ``value``."""
    model = TSN(width=8)
    with torch.no_grad():
        for tensor in model.state_dict().values():
            if tensor.is_floating_point():
                tensor.fill_(value)
    return save_tsn(model, folder)


def test_eval_tsn_gives_a_zeroed_model_chance_accuracy_and_refuses_a_nan_model(tiny_data, tmp_path):
    zero = _filled_checkpoint(tmp_path / "zero", 0.0)
    out = tmp_path / "zero.json"
    res = iosg("eval-tsn", "--data", str(tiny_data), "--model", str(zero), "--split", "train", "--ways", "3",
               "--episodes", "60", "--out", str(out))
    assert res.returncode == 0, res.stderr
    r = json.loads(out.read_text())["results"][0]
    assert r["accuracy"] == pytest.approx(1 / 3) and r["ties"] == 60       # every candidate scores 0.5: ties split
    assert r["ci95_low"] == pytest.approx(1 / 3) and r["ci95_high"] == pytest.approx(1 / 3)
    assert "bootstrap over target objects" in r["ci_method"]
    assert "tied for the top score in 60 of 60" in " ".join(res.stderr.split())
    nan = _filled_checkpoint(tmp_path / "nan", float("nan"))
    res = iosg("eval-tsn", "--data", str(tiny_data), "--model", str(nan), "--split", "train", "--ways", "3",
               "--episodes", "60", "--out", str(tmp_path / "nan.json"))
    assert res.returncode == 2 and "NaN" in res.stderr and "fix:" in res.stderr and "Traceback" not in res.stderr
    assert str(nan) in res.stderr and not (tmp_path / "nan.json").exists()


def test_eval_tsn_never_writes_over_its_inputs_or_into_an_unwritable_place(tiny_data, tmp_path):
    from iosg_cli.evaluation.inputs import tsn_eval_inputs
    from iosg_cli.fileio import refuse_input_as_output

    model = save_tsn(TSN(width=8), tmp_path / "model")
    for out in (tiny_data / "index.json", model / "config.json"):
        before = out.read_bytes()
        res = iosg("eval-tsn", "--data", str(tiny_data), "--model", str(model), "--split", "train", "--ways", "3",
                   "--episodes", "10", "--out", str(out))
        assert res.returncode == 2 and "--out" in res.stderr and "replace the input" in res.stderr, res.stderr
        assert "Traceback" not in res.stderr and out.read_bytes() == before
    first_object = next(e["file"] for e in load_index(tiny_data)["objects"] if e["views"])
    for out in (tiny_data / first_object, tiny_data, model / "model.safetensors", model):
        with pytest.raises(IosgError, match="replace the input"):
            refuse_input_as_output(out, tsn_eval_inputs(tiny_data, [str(model)]), "--out")
    refuse_input_as_output(tmp_path / "eval.json", tsn_eval_inputs(tiny_data, [str(model)]), "--out")   # allowed
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    res = iosg("eval-tsn", "--data", str(tiny_data), "--model", str(model), "--split", "train", "--ways", "3",
               "--episodes", "10", "--out", str(blocker / "eval.json"))
    assert res.returncode == 2 and "cannot be created" in res.stderr and "Traceback" not in res.stderr
    assert "3-way" not in res.stdout                       # refused before any evaluation


def test_eval_tsn_without_model_protects_the_shipped_default(tmp_path):
    """No --model means the shipped zoo:tsn-default: its files are inputs too. The dataset is missing, so even
    a broken check could not reach the point of writing: only the refusal is checked."""
    from iosg_cli.evaluation.inputs import tsn_eval_inputs
    from iosg_cli.fileio import refuse_input_as_output
    from iosg_cli.zoo.resolve import resolve_model

    shipped = resolve_model("zoo:tsn-default")
    for target in (shipped / "config.json", shipped / "model.safetensors", shipped):
        with pytest.raises(IosgError, match="replace the input"):
            refuse_input_as_output(target, tsn_eval_inputs(tmp_path, []), "--out")
    config = shipped / "config.json"
    before = config.read_bytes()
    res = iosg("eval-tsn", "--data", str(tmp_path / "no-data"), "--out", str(config))
    assert res.returncode == 2 and "--out" in res.stderr and "replace the input" in res.stderr, res.stderr
    assert "config.json" in res.stderr and config.read_bytes() == before and "Traceback" not in res.stderr


def test_tsn_ablation_checks_its_output_before_training(tmp_path):
    from iosg_cli.commands.tsn import tsn_ablation_command

    data = tmp_path / "data"
    data.mkdir()
    (data / "index.json").write_text("{}")
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    runs = tmp_path / "runs"
    res = iosg("tsn-ablation", "--data", str(data), "--out-dir", str(runs), "--steps", "1",
               "--out", str(blocker / "t.json"))
    assert res.returncode == 2 and "--out" in res.stderr and "cannot be created" in res.stderr, res.stderr
    assert "Traceback" not in res.stderr and not runs.exists()              # nothing trained, nothing made
    for out, message in ((data / "index.json", "replace the input"), (runs, "replace the input"),
                         (runs / "rgb-both" / "t.json", "inside the run folder")):
        with pytest.raises(IosgError, match=message):
            tsn_ablation_command(data=data, out_dir=runs, steps=1, splits=["test"], ways=2, episodes=10, seed=0,
                                 out=out)
        assert not runs.exists()
    assert (data / "index.json").read_text() == "{}" and blocker.read_text() == "x"


def refused(res, *words):
    """One clear refusal: exit 2, the words and a fix, no traceback."""
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr and "fix:" in res.stderr, res.stderr
    for word in words:
        assert word in res.stderr, (word, res.stderr)


TINY_CATALOG = ("--limit", "24", "--random-urdfs", "0", "--novel", "0")


def test_gen_data_refuses_foreign_folders_and_other_rendering_settings(tiny_data, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(tiny_data, data)
    before = tree(data)
    res = iosg("gen-data", "--out", str(data), *TINY_CATALOG, "--views", "4")
    refused(res, f"{data / 'iosg-data.json'}: views_per_object: this dataset was made with --views 3, not --views 4",
            "rerun with --views 3 (or leave --views out")
    assert tree(data) == before
    stamps = {p.name: p.stat().st_mtime_ns for p in (data / "objects").iterdir()}
    res = iosg("gen-data", "--out", str(data), *TINY_CATALOG)          # settings left out: the dataset's own
    assert res.returncode == 0, res.stderr
    assert {p.name: p.stat().st_mtime_ns for p in (data / "objects").iterdir()} == stamps    # nothing made again
    assert load_index(data)["config"] == load_index(tiny_data)["config"]
    (data / "iosg-data.json").unlink()                 # a dataset from before the marker: index.json tells
    before = tree(data)
    res = iosg("gen-data", "--out", str(data), *TINY_CATALOG, "--refs", "3")
    refused(res, f"{data / 'index.json'}: refs_per_object: this dataset was made with --refs 2, not --refs 3")
    assert tree(data) == before
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "index.json").write_text('{"name": "mine"}')
    res = iosg("gen-data", "--out", str(foreign), "--limit", "1", "--random-urdfs", "0", "--novel", "0")
    refused(res, "not made by 'iosg gen-data' (it holds index.json)", "give a new or empty folder for --out")
    assert tree(foreign) == {"index.json": b'{"name": "mine"}'}


TSN_OPTIONS = ("--objects-per-episode", "5", "--threads", "1")


def test_train_tsn_refuses_foreign_folders_and_other_settings_on_resume(tiny_data, tmp_path):
    run = tmp_path / "run"
    res = iosg("train-tsn", "--data", str(tiny_data), "--run", str(run), "--steps", "2", "--width", "8",
               "--checkpoint-every", "2", *TSN_OPTIONS)
    assert res.returncode == 0, res.stderr
    before = tree(run)
    for given, words in ((("--width", "16"), "this run was started with --width 8, not --width 16"),
                         (("--input", "rgb"), "this run was started with --input crop-rgbd, not --input rgb"),
                         (("--seed", "4"), "this run was started with --seed 0, not --seed 4"),
                         (("--leave-out", "blocks"), "started with no --leave-out, not --leave-out blocks")):
        res = iosg("train-tsn", "--data", str(tiny_data), "--run", str(run), "--steps", "4", *given, *TSN_OPTIONS)
        refused(res, words, "or train into a new --run folder")
        assert tree(run) == before, given
    res = iosg("train-tsn", "--data", str(tiny_data), "--run", str(run), "--steps", "4", "--threads", "1")
    assert res.returncode == 0, res.stderr                    # settings left out: the run's own
    assert load_tsn(run / "checkpoints" / "00000004").config.width == 8
    assert json.loads((run / "run.json").read_text())["train"]["objects_per_episode"] == 5
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "run.json").write_text('{"name": "mine"}')
    (foreign / "training_curve.png").write_bytes(b"mine")
    before = tree(foreign)
    res = iosg("train-tsn", "--data", str(tiny_data), "--run", str(foreign), "--steps", "2", *TSN_OPTIONS)
    refused(res, "not made by 'iosg train-tsn' (it holds run.json, training_curve.png)")
    assert tree(foreign) == before


def test_train_tsn_resumes_only_on_its_own_data_and_fresh_never_mixes_checkpoints(tiny_data, tmp_path):
    run = tmp_path / "run"
    res = iosg("train-tsn", "--data", str(tiny_data), "--run", str(run), "--steps", "2", "--width", "8",
               "--checkpoint-every", "2", *TSN_OPTIONS)
    assert res.returncode == 0, res.stderr
    moved, other = tmp_path / "moved", tmp_path / "other"
    shutil.copytree(tiny_data, moved)
    shutil.copytree(tiny_data, other)
    index = json.loads((other / "index.json").read_text())
    dropped = next(e for e in index["objects"] if e["split"] == "train" and e["views"])
    index["objects"].remove(dropped)                         # one training object fewer
    (other / "index.json").write_text(json.dumps(index))
    before = tree(run)
    res = iosg("train-tsn", "--data", str(other), "--run", str(run), "--steps", "4", *TSN_OPTIONS)
    refused(res, f"this run was trained on --data {tiny_data}", "resume with --data")
    assert tree(run) == before
    res = iosg("train-tsn", "--data", str(tiny_data), "--run", str(run), "--steps", "4", "--fresh", *TSN_OPTIONS)
    refused(res, "--fresh: the run folder already holds checkpoints (last: 00000002)", "give a new --run folder")
    assert tree(run) == before
    res = iosg("train-tsn", "--data", str(moved), "--run", str(run), "--steps", "4", *TSN_OPTIONS)
    assert res.returncode == 0, res.stderr                    # the same data in another folder resumes
    assert (run / "checkpoints" / "last").read_text().strip() == "00000004"


def test_train_tsn_refuses_a_run_folder_another_process_holds_and_a_damaged_checkpoint(tiny_data, tmp_path):
    run = tmp_path / "run"
    train_tsn(tiny_data, run, config_from_options(width=8),
              TSNTrainConfig(steps=2, checkpoint_every=1, val_every=2, objects_per_episode=5, views_per_object=2,
                             val_episodes=10, threads=1))
    assert (run / "training_curve.png").is_file()
    with held_lock(run, "train-tsn") as holder:
        before = tree(run)
        res = iosg("train-tsn", "--data", str(tiny_data), "--run", str(run), "--steps", "3", "--threads", "1")
        refused(res, f"another process is writing in this folder: pid {holder.pid} on {socket.gethostname()}",
                "wait until that train-tsn ends")
        assert tree(run) == before
    (run / "checkpoints" / "00000002" / "trainer_state.json").write_text("garbage{")
    before = tree(run)
    res = iosg("train-tsn", "--data", str(tiny_data), "--run", str(run), "--steps", "3", "--threads", "1")
    refused(res, "trainer_state.json: the checkpoint file is not valid JSON",
            "resume from the earlier checkpoint 00000001")
    assert tree(run) == before
