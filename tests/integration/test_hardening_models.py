"""Bad checkpoints, damaged datasets and misbehaving perception plugins: one clear error, exit 2, nothing written.

Real parts only: checkpoints saved with the project's own code, a dataset written by ``iosg gen-data``,
plugins installed as distributions (dist-info + entry_points.txt) and found through their entry points,
and the CLI run as a subprocess.
"""

import json
import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from iosg_cli.errors import IosgError
from iosg_cli.models.checkpoint import load_checkpoint
from iosg_cli.models.coordinator import CoordinatorModel, save_coordinator
from iosg_cli.models.dqn import DQNModel, save_dqn
from iosg_cli.models.tsn import TSN, save_tsn

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.plugins import install_fake_plugin  # noqa: E402

PLUGIN_DIST = "iosg-hardening-plugins"


def iosg(*args, env=None):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True,
                          env={**os.environ, "COLUMNS": "250", **(env or {})})


def refused(res, *fragments):
    """The CLI exited 2 with one message holding every fragment, a fix and no traceback."""
    text = " ".join(res.stderr.split())
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and "fix:" in text, res.stderr
    for fragment in fragments:
        assert fragment in text, (fragment, res.stderr)
    return text


# ---------------------------------------------------------------- 1. config.json values

def _edit_config(folder, **changes):
    path = folder / "config.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), **changes}))
    return path


CHECKPOINTS = {
    "tsn": (lambda: TSN(width=4, embed_dim=8, relation_hidden=8), save_tsn, TSN),
    "iosg-dqn": (lambda: DQNModel(width=4, dilations=(1,)), save_dqn, DQNModel),
    "iosg-coordinator": (lambda: CoordinatorModel(trunk_width=2, feature_width=4, head_width=4),
                         save_coordinator, CoordinatorModel),
}

BAD_VALUES = [
    ("tsn", "width", -3, "must be an integer from 1 to 512"),
    ("tsn", "width", "16", "must be an integer"),
    ("tsn", "crop_size", 0, "must be an integer from 8"),
    ("tsn", "embed_dim", 8.5, "must be an integer"),
    ("tsn", "reference_views", 4.0, "must be 1, 4 or 8"),
    ("tsn", "arch", ["resnet18"], "must be one of resnet18, resnet50"),
    ("iosg-dqn", "width", -16, "must be an integer from 4 to 512"),
    ("iosg-dqn", "num_rotations", -4, "must be an integer from 1 to 128"),
    ("iosg-dqn", "num_rotations", "16", "must be an integer"),
    ("iosg-dqn", "in_channels", 3, "must be 5"),
    ("iosg-dqn", "rotate_stride", 0, "must be an integer from 1"),
    ("iosg-dqn", "dilations", 5, "must be a list of 0 to 16 integers"),
    ("iosg-dqn", "dilations", [1, -2], "must be a list of 0 to 16 integers from 1 to 64"),
    ("iosg-dqn", "resnet_blocks", [2, 2], "must be a list of 3 integers"),
    ("iosg-coordinator", "crop_size", -61, "must be an integer from 9 to 255"),
    ("iosg-coordinator", "trunk_width", "8", "must be an integer"),
    ("iosg-coordinator", "head_width", 0, "must be an integer from 1"),
    ("iosg-coordinator", "feature_std", [1, 1, "x", 1, 1], "must be a list of 5 finite numbers"),
    ("iosg-coordinator", "feature_mean", [0, 0, 0], "must be a list of 5 finite numbers"),
    ("iosg-coordinator", "depth_scale", -0.1, "must be a number above 0"),
    ("iosg-coordinator", "tau", 1.5, "must be a number from 0 to 1"),
    ("iosg-coordinator", "tau", "0.5", "must be a number from 0 to 1"),
]


@pytest.mark.parametrize("kind, field, value, problem", BAD_VALUES)
def test_bad_config_values_name_the_file_the_field_and_the_fix(tmp_path, kind, field, value, problem):
    make, save, cls = CHECKPOINTS[kind]
    folder = save(make(), tmp_path / "ckpt")
    load_checkpoint(folder, kind, cls)                         # the untouched checkpoint loads
    config = _edit_config(folder, **{field: value})
    with pytest.raises(IosgError) as info:
        load_checkpoint(folder, kind, cls)
    err = info.value
    assert err.source == str(config) and err.field == field, str(err)
    assert problem in err.message and repr(value) in err.message and f"valid {kind}" in err.message, str(err)
    assert err.fix.startswith(f"set {field} to ") and "restore the checkpoint's config.json" in err.fix


def _bundle(folder):
    """A real policy bundle: dqn/ and coordinator/ saved with the project's own code."""
    save_dqn(CHECKPOINTS["iosg-dqn"][0](), folder / "dqn")
    save_coordinator(CHECKPOINTS["iosg-coordinator"][0](), folder / "coordinator")
    return folder


@pytest.mark.parametrize("part, field, value", [("dqn", "num_rotations", -4), ("coordinator", "crop_size", "61")])
def test_eval_refuses_a_bundle_with_a_bad_config_value(tmp_path, part, field, value):
    bundle = _bundle(tmp_path / "bundle")
    config = _edit_config(bundle / part, **{field: value})
    out = tmp_path / "r.json"
    res = iosg("eval", "coordination-01", "--policy", "iosg-coordinator", "--model", str(bundle), "--trials", "1",
               "--max-motions", "1", "--out", str(out))
    refused(res, f"{config}: {field}: must be an integer", f"got {value!r}", f"set {field} to an integer")
    assert "negative dimension" not in res.stderr and "not all arguments converted" not in res.stderr
    assert not out.exists()


# ---------------------------------------------------------------- 3-5. perception plugins

BAD_BACKENDS = '''
import numpy as np

from iosg_cli.perception.segmenters import OracleSegmenter


class Good:
    def __init__(self, **options):
        pass

    def score(self, reference, segments):
        return np.full(len(segments), 0.5)


class Raises(Good):
    def score(self, reference, segments):
        raise RuntimeError("similarity weights not found")


class String(Good):
    def score(self, reference, segments):
        return "high"


class Nothing(Good):
    def score(self, reference, segments):
        return None


class Short(Good):
    def score(self, reference, segments):
        return np.full(len(segments) - 1, 0.5)


class Nan(Good):
    def score(self, reference, segments):
        out = np.full(len(segments), 0.5)
        out[1] = np.nan
        return out


class AboveOne(Good):
    def score(self, reference, segments):
        return np.full(len(segments), 1.7)


class NoMethod:
    def __init__(self, **options):
        pass


class FactoryRaises:
    def __init__(self, **options):
        raise ValueError("needs an API key")


class Segments:
    def __init__(self, **options):
        self.oracle = OracleSegmenter()

    def masks(self, rgb, depth, camera, truth):
        return self.oracle.segment(rgb, depth, camera, truth)


class SegRaises(Segments):
    def segment(self, rgb, depth, camera, truth=None):
        raise ZeroDivisionError("division by zero in the clustering")


class SegUint8(Segments):
    def segment(self, rgb, depth, camera, truth=None):
        return [m.astype(np.uint8) for m in self.masks(rgb, depth, camera, truth)]


class SegShape(Segments):
    def segment(self, rgb, depth, camera, truth=None):
        return [m[:-1] for m in self.masks(rgb, depth, camera, truth)]


class SegNone(Segments):
    def segment(self, rgb, depth, camera, truth=None):
        return None
'''

SIMILARITY_ENTRIES = {"good": "Good", "raises": "Raises", "string": "String", "nothing": "Nothing",
                      "short": "Short", "nan": "Nan", "above-one": "AboveOne", "no-method": "NoMethod",
                      "factory-raises": "FactoryRaises"}
SEGMENTER_ENTRIES = {"seg-raises": "SegRaises", "seg-uint8": "SegUint8", "seg-shape": "SegShape",
                     "seg-none": "SegNone", "seg-no-method": "NoMethod"}


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory):
    site = tmp_path_factory.mktemp("site")
    module = PLUGIN_DIST.replace("-", "_")
    entries = ("[iosg.similarity]\n" + "".join(f"{k} = {module}:{v}\n" for k, v in SIMILARITY_ENTRIES.items())
               + "[iosg.segmenters]\n" + "".join(f"{k} = {module}:{v}\n" for k, v in SEGMENTER_ENTRIES.items()))
    install_fake_plugin(site, PLUGIN_DIST, BAD_BACKENDS, entries)
    install_fake_plugin(site, "iosg-fancy-similarity", "raise ImportError('needs the package fancy_model')\n",
               "[iosg.similarity]\nfancy = iosg_fancy_similarity:Fancy\n")
    return {"PYTHONPATH": str(site)}


SCORE_ONE_SCENE = """
import json, sys
import numpy as np
from iosg_cli.errors import IosgError
from iosg_cli.perception.pipeline import observation_reference, similarity_map
from iosg_cli.scene.loader import load_scene
from iosg_cli.scene.shipped import shipped_root
from iosg_cli.sim.env import TabletopEnv

with TabletopEnv() as env:
    env.load(load_scene(shipped_root() / "confusing" / "confusing-01.yaml"), np.random.default_rng(0))
    obs, truth = env.observe(), env.truth()
ref = observation_reference(obs, truth=truth)
out = {}
for segmenter, similarity in json.loads(sys.argv[1]):
    try:
        result = similarity_map(obs, ref, segmenter, similarity, truth=truth)
        out[f"{segmenter}/{similarity}"] = f"ok {len(result.segments)} {result.scores.tolist()}"
    except IosgError as exc:
        out[f"{segmenter}/{similarity}"] = str(exc)
print(json.dumps(out))
"""

# (segmenter, similarity) -> what the one message says after naming the backend
PERCEPTION_CASES = {
    ("oracle", "raises"): "failed in score(): RuntimeError: similarity weights not found",
    ("oracle", "string"): "returned a str ('high') instead of an array of",
    ("oracle", "nothing"): "returned None instead of an array of",
    ("oracle", "short"): "scores for",
    ("oracle", "nan"): "returned nan for segment 1",
    ("oracle", "above-one"): "returned 1.7 for segment 0",
    ("oracle", "no-method"): "has no score() method",
    ("oracle", "factory-raises"): "could not be created: ValueError: needs an API key",
    ("seg-raises", "good"): "failed in segment(): ZeroDivisionError: division by zero in the clustering",
    ("seg-uint8", "good"): "returned mask 0 of dtype uint8, expected bool",
    ("seg-shape", "good"): "returned mask 0 of shape",
    ("seg-none", "good"): "returned None instead of a list of boolean masks",
    ("seg-no-method", "good"): "has no segment() method",
}


def test_misbehaving_plugins_are_named_with_their_error_and_a_fix(plugin_env):
    cases = [list(c) for c in PERCEPTION_CASES] + [["oracle", "good"], ["oracle", "color-hist"]]
    res = subprocess.run([sys.executable, "-c", SCORE_ONE_SCENE, json.dumps(cases)], capture_output=True,
                         text=True, env={**os.environ, **plugin_env})
    assert res.returncode == 0, res.stderr                     # every failure was an IosgError, no traceback
    out = json.loads(res.stdout.splitlines()[-1])
    good, hist = out.pop("oracle/good"), out.pop("oracle/color-hist")
    segments = int(good.split()[1])
    assert segments >= 2 and good.endswith(f"{[0.5] * segments}") and hist.startswith(f"ok {segments} ")
    for (segmenter, similarity), problem in PERCEPTION_CASES.items():
        kind, name = ("segmenter", segmenter) if segmenter != "oracle" else ("similarity", similarity)
        message = out[f"{segmenter}/{similarity}"]
        assert message.startswith(f"--{kind}: {kind} {name!r} (plugin {PLUGIN_DIST}) "), message
        assert problem in message, (problem, message)
        assert f"fix: fix or update the plugin {PLUGIN_DIST}" in message, message
    assert f"returned {segments - 1} scores for {segments} segments" in out["oracle/short"]


def test_a_builtin_backend_failing_is_named_too():
    from iosg_cli.perception.pipeline import observation_reference, similarity_map
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.scene.shipped import shipped_root
    from iosg_cli.sim.env import TabletopEnv

    with TabletopEnv() as env:
        env.load(load_scene(shipped_root() / "confusing" / "confusing-01.yaml"), np.random.default_rng(0))
        obs = env.observe()
    with pytest.raises(IosgError) as info:                     # the oracle needs the simulator's ids
        similarity_map(obs, observation_reference(obs), "oracle", "color-hist")
    assert str(info.value).startswith("--segmenter: segmenter 'oracle' (built-in) failed in segment(): ValueError: "
                                      "the oracle segmenter needs simulator ground truth"), str(info.value)
    assert "choose another segmenter" in info.value.fix


@pytest.mark.parametrize("segmenter, similarity, problem", [
    ("oracle", "raises", "failed in score(): RuntimeError: similarity weights not found"),
    ("oracle", "above-one", "returned 1.7 for segment 0"),
    ("seg-uint8", "color-hist", "returned mask 0 of dtype uint8, expected bool"),
])
def test_scenes_render_names_the_plugin_and_writes_nothing(plugin_env, tmp_path, segmenter, similarity, problem):
    out = tmp_path / "s.png"
    res = iosg("scenes", "render", "confusing-01", "--segmenter", segmenter, "--similarity", similarity,
               "--out", str(out), env=plugin_env)
    name = similarity if segmenter == "oracle" else segmenter
    refused(res, f"'{name}' (plugin {PLUGIN_DIST})", problem, f"fix: fix or update the plugin {PLUGIN_DIST}")
    assert not out.exists()


def test_eval_names_a_plugin_whose_factory_raises(plugin_env, tmp_path):
    out = tmp_path / "r.json"
    res = iosg("eval", "confusing-03", "--policy", "random", "--trials", "1", "--max-motions", "1",
               "--segmenter", "oracle", "--similarity", "factory-raises", "--out", str(out), env=plugin_env)
    refused(res, f"similarity 'factory-raises' (plugin {PLUGIN_DIST}) could not be created: "
                 "ValueError: needs an API key")
    assert not out.exists()


@pytest.mark.parametrize("command", [
    ["eval", "confusing-03", "--policy", "random", "--trials", "1", "--max-motions", "1"],
    ["scenes", "render", "confusing-01"],
])
def test_a_plugin_that_failed_to_import_says_so(plugin_env, tmp_path, command):
    out = tmp_path / ("r.json" if command[0] == "eval" else "s.png")
    res = iosg(*command, "--similarity", "fancy", "--out", str(out), env=plugin_env)
    text = refused(res, "similarity 'fancy' (iosg_fancy_similarity:Fancy, from iosg-fancy-similarity) failed to "
                        "load: ImportError: needs the package fancy_model")
    assert "unknown similarity" not in text and not out.exists()
    res = iosg(*command, "--similarity", "fancyy", "--out", str(out), env=plugin_env)   # a typo
    text = refused(res, "unknown similarity 'fancyy'", "failed to load, see 'iosg plugins list': fancy")
    assert not out.exists()


# ---------------------------------------------------------------- 2. damaged dataset files

@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """A tiny matching dataset written by ``iosg gen-data`` (its options, to rerun it) and a TSN to score it."""
    base = tmp_path_factory.mktemp("gen")
    options = ["--limit", "4", "--views", "2", "--refs", "1", "--random-urdfs", "0", "--novel", "0",
               "--workers", "1", "--seed", "1"]
    res = iosg("gen-data", "--out", str(base / "data"), *options)
    assert res.returncode == 0, res.stderr
    return base / "data", options, save_tsn(TSN(width=4, embed_dim=8, relation_hidden=8), base / "tsn")


@pytest.fixture
def dataset(generated, tmp_path):
    import shutil

    data, options, model = generated
    copy = shutil.copytree(data, tmp_path / "data")
    first = sorted((copy / "objects").glob("*.npz"))[0]
    return copy, options, model, first


def _eval_tsn(data, model, out):
    return iosg("eval-tsn", "--data", str(data), "--model", str(model), "--split", "train", "--ways", "2",
                "--episodes", "10", "--out", str(out))


def test_a_truncated_object_file_is_named_and_gen_data_remakes_it(dataset, tmp_path):
    from iosg_cli.data.dataset import load_split

    data, options, model, damaged = dataset
    good = damaged.read_bytes()
    damaged.write_bytes(good[: len(good) // 2])
    out = tmp_path / "eval.json"
    fix = "delete this file and rerun 'iosg gen-data' with the same --out and options"
    refused(_eval_tsn(data, model, out), f"{damaged}: object file is truncated or corrupt", "BadZipFile", fix)
    assert not out.exists()
    run = tmp_path / "run"
    refused(iosg("train-tsn", "--data", str(data), "--run", str(run), "--steps", "1", "--width", "4"),
            f"{damaged}: object file is truncated or corrupt", fix)
    assert not (run / "checkpoints").exists()
    damaged.unlink()                                              # the fix, as the message says
    assert iosg("gen-data", "--out", str(data), *options).returncode == 0
    assert damaged.read_bytes() == good                           # made again, exactly
    assert len(load_split(data, "train")) == 4
    res = _eval_tsn(data, model, out)
    assert res.returncode == 0, res.stderr
    assert json.loads(out.read_text())["results"][0]["episodes"] == 10


def _rewrite(path, change):
    """Rewrite the npz at ``path`` with ``change(arrays)`` applied to its arrays."""
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    np.savez_compressed(path, **arrays)


def test_corrupt_or_incomplete_object_files_are_named(dataset):
    from iosg_cli.data.dataset import load_split

    data, _, _, damaged = dataset
    good = damaged.read_bytes()
    with zipfile.ZipFile(damaged) as z:                           # flip a byte inside one member's data
        info = z.getinfo("views_rgb.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + info.compress_size // 2
    flipped = bytearray(good)
    flipped[start] ^= 0xFF
    damaged.write_bytes(bytes(flipped))
    cases = [("truncated or corrupt", None)]
    damaged_cases = [("lacks the array 'refs_mask'", lambda a: a.pop("refs_mask")),
                     ("inconsistent: views_rgb (2, 32, 32, 3), views_depth (1, 32, 32)",
                      lambda a: a.update(views_depth=a["views_depth"][:1]))]
    for problem, change in cases + damaged_cases:
        if change is not None:
            damaged.write_bytes(good)
            _rewrite(damaged, change)
        with pytest.raises(IosgError) as info:
            load_split(data, "train")
        assert info.value.source == str(damaged) and problem in info.value.message, str(info.value)
        assert "rerun 'iosg gen-data'" in info.value.fix
    damaged.unlink()
    with pytest.raises(IosgError, match="missing \\(listed in index.json\\)"):
        load_split(data, "train")
