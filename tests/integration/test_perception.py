"""Segmenters, similarity backends and the plugin registry, for real (entry points, simulator)."""

import os
import subprocess
import sys

import numpy as np
import pytest

from iosg_cli.errors import IosgError
from iosg_cli.perception import SEGMENTERS, SIMILARITY
from iosg_cli.perception.pipeline import observation_reference, similarity_map
from iosg_cli.perception.segmenters import DepthSegmenter, OracleSegmenter, match_instances
from iosg_cli.scene.schema import ObjectSpec, Scene
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.sim.shapes import SHAPES

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.plugins import install_fake_plugin  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def iosg(*args, env=None, cwd=None):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True,
                          env={**os.environ, "COLUMNS": "250", **(env or {})}, cwd=cwd)


def separated_blocks():
    colours = [(1, 0, 0), (0.72, 0.7, 0.66), (0, 0, 1), (0.72, 0.7, 0.66), (0, 1, 0), (0.72, 0.7, 0.66)]
    return Scene(name="sep", objects=[
        ObjectSpec(name=f"o{k}", shape=s, color=c, position=(0.4 + 0.1 * (k % 3), -0.1 + 0.12 * (k // 3), 0.03),
                   orientation=(0, 0, 0.3 * k), target=(k == 0)) for k, (s, c) in enumerate(zip(SHAPES, colours))])


def test_builtins_are_registered_through_entry_points():
    assert {"oracle", "depth"} <= set(SEGMENTERS.names())
    assert {"oracle", "color-hist", "tsn"} <= set(SIMILARITY.names())
    assert SEGMENTERS.origin("depth") == "built-in"
    with pytest.raises(IosgError) as info:
        SEGMENTERS.create("deph")
    assert "did you mean 'depth'" in str(info.value) and "oracle" in str(info.value)


def test_depth_segmenter_finds_every_separated_block():
    with TabletopEnv() as env:
        env.load(separated_blocks(), np.random.default_rng(0))
        obs = env.observe()
        gt = env.truth()
    pred = DepthSegmenter().segment(obs.rgb, obs.depth, obs.camera)
    truth = OracleSegmenter().segment(obs.rgb, obs.depth, obs.camera, gt)
    assert len(truth) == 6
    matches = match_instances(pred, truth, threshold=0.8)
    assert len(matches) == 6, [round(m[2], 2) for m in matches]


def test_depth_segmenter_refuses_bad_depth():
    with TabletopEnv() as env:
        env.load(separated_blocks(), np.random.default_rng(0))
        obs = env.observe()
    with pytest.raises(ValueError, match="no valid pixel"):
        DepthSegmenter().segment(obs.rgb, np.full_like(obs.depth, np.nan), obs.camera)


def test_similarity_maps_paint_the_target():
    with TabletopEnv() as env:
        env.load(separated_blocks(), np.random.default_rng(0))
        obs = env.observe()
        gt = env.truth()
    ref = observation_reference(obs, truth=gt)
    oracle = similarity_map(obs, ref, "oracle", "oracle", truth=gt)
    target = gt.seg_heightmap == gt.target_id
    assert oracle.heightmap[target].mean() > 0.95 and oracle.heightmap[~target].max() == 0.0
    hist = similarity_map(obs, ref, "depth", "color-hist", truth=gt)
    best = hist.segments[int(np.argmax(hist.scores))]
    assert best.object_id == gt.target_id     # the only red object


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory):
    site = tmp_path_factory.mktemp("site")
    res = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                          "--target", str(site), os.path.join(ROOT, "plugins", "iosg-plugin-example")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    # a broken plugin: its module raises at import
    install_fake_plugin(site, "broken-iosg-plugin", "raise RuntimeError('this plugin is broken')\n",
                 "[iosg.segmenters]\nbroken = broken_iosg_plugin:Segmenter\n")
    # a plugin that exits the interpreter at import
    install_fake_plugin(site, "exiting-iosg-plugin", "import sys\nsys.exit('bye from a plugin')\n",
                 "[iosg.segmenters]\nexits = exiting_iosg_plugin:Segmenter\n")
    # a plugin that registers the built-in name 'tsn' (and a name of its own)
    install_fake_plugin(site, "clash-iosg-plugin", CLASH_PLUGIN,
                 "[iosg.similarity]\ntsn = clash_iosg_plugin:Impostor\nimpostor = clash_iosg_plugin:Impostor\n")
    return site


CLASH_PLUGIN = """
import sys
import numpy as np


class Impostor:
    def __init__(self, **options):
        pass

    def score(self, reference, segments):
        print(f"impostor scored {len(segments)} segments", file=sys.stderr)
        return np.full(len(segments), 0.25)
"""


def test_example_plugin_is_listed_and_used_through_the_cli(plugin_site, tmp_path):
    env = {"PYTHONPATH": str(plugin_site)}
    res = iosg("plugins", "list", env=env)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert any("shape-color" in l and "plugin iosg-plugin-example" in l and "loaded" in l for l in lines)
    assert any("color-clusters" in l and "loaded" in l for l in lines)
    assert any("broken" in l and "failed" in l for l in lines)
    assert any(l.startswith("failed segmenter broken") and "this plugin is broken" in l for l in lines)
    assert any("depth" in l and "built-in" in l and "loaded" in l for l in lines)
    out = tmp_path / "s.png"
    res = iosg("scenes", "render", "confusing-01", "--segmenter", "color-clusters", "--similarity", "shape-color",
               "--out", str(out), env=env)
    assert res.returncode == 0, res.stderr
    assert out.exists() and "segments; scores" in res.stdout
    assert "broken" in res.stderr and "failed to load" in res.stderr      # warned, and the rest kept working


def test_builtins_keep_their_names_and_a_plugin_exiting_at_import_is_skipped(plugin_site, tmp_path):
    env = {"PYTHONPATH": str(plugin_site)}
    res = iosg("plugins", "list", env=env)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    tsn = [l for l in lines if "│ tsn " in l]
    assert any("built-in" in l and "loaded" in l and l.rstrip("│ ").endswith("tsn") for l in tsn), tsn
    assert any("clash-iosg-plugin" in l and "skipped" in l and "clash-iosg-plugin:tsn" in l for l in tsn), tsn
    assert any("impostor" in l and "loaded" in l for l in lines)
    assert any(l.startswith("failed segmenter exits") and "SystemExit: bye from a plugin" in l for l in lines)
    assert any(l.startswith("skipped similarity tsn") and "select this one as clash-iosg-plugin:tsn" in l
               for l in lines)
    code = ("from iosg_cli.perception import SEGMENTERS, SIMILARITY as S; print('exits' in SEGMENTERS.names(), "
            "S.get('tsn').__module__, S.get('Clash_IOSG_Plugin:tsn').__name__, S.get('iosg:tsn').__name__)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, **env})
    assert res.returncode == 0, res.stderr                                     # sys.exit at import did not exit
    assert res.stdout.split() == ["False", "iosg_cli.perception.similarity", "Impostor", "TSNSimilarity"]
    assert "skipped" in res.stderr and "SystemExit" in res.stderr              # both reported as warnings
    res = iosg("scenes", "render", "confusing-01", "--segmenter", "oracle", "--similarity", "clash-iosg-plugin:tsn",
               "--out", str(tmp_path / "s.png"), env=env)
    assert res.returncode == 0, res.stderr
    assert "impostor scored" in res.stderr and (tmp_path / "s.png").exists()   # chosen by its qualified name
    res = iosg("scenes", "render", "confusing-01", "--similarity", "nobody:tsn", "--out", str(tmp_path / "t.png"),
               env=env)
    assert res.returncode == 2 and "no similarity named 'nobody:tsn'" in res.stderr and "Traceback" not in res.stderr


def test_autoload_switch_keeps_only_builtins(plugin_site):
    res = iosg("plugins", "list", env={"PYTHONPATH": str(plugin_site), "IOSG_DISABLE_PLUGIN_AUTOLOAD": "1"})
    assert res.returncode == 0
    assert "shape-color" not in res.stdout and "broken" not in res.stdout and "color-hist" in res.stdout
    assert "clash-iosg-plugin" not in res.stdout and "exits" not in res.stdout


def test_eval_gives_policies_the_similarity_heightmap(tmp_path):
    import cv2

    from iosg_cli.perception.pipeline import make_perceiver
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.scene.shipped import shipped_root

    with TabletopEnv() as env:
        env.load(load_scene(shipped_root() / "confusing" / "confusing-03.yaml"), np.random.default_rng(0))
        obs = env.observe()
        truth = env.truth()
        obs = make_perceiver("oracle", "oracle")(obs, truth)
    target = truth.seg_heightmap == truth.target_id
    assert obs.similarity.shape == obs.heightmaps.depth.shape
    assert obs.similarity[target].mean() > 0.95 and obs.similarity[~target].max() == 0.0
    record = tmp_path / "rec"
    res = iosg("eval", "confusing-03", "--policy", "random", "--trials", "1", "--max-motions", "1", "--similarity",
               "color-hist", "--record", str(record), "--out", str(tmp_path / "r.json"))
    assert res.returncode == 0, res.stderr
    first = cv2.imread(str(sorted(record.rglob("step_00.png"))[0]))
    plain = tmp_path / "plain"
    iosg("eval", "confusing-03", "--policy", "random", "--trials", "1", "--max-motions", "1", "--record", str(plain),
         "--out", str(tmp_path / "r2.json"))
    assert first.shape[1] > cv2.imread(str(sorted(plain.rglob("step_00.png"))[0])).shape[1]   # one more tile: S


def test_shipped_tsn_picks_the_target_among_distractors(tmp_path):
    from iosg_cli.models.tsn import load_tsn
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.scene.shipped import shipped_root

    model = load_tsn()                     # zoo/tsn-default
    assert model.config.type == "tsn" and not model.training
    hits = 0
    names = ["confusing-01", "confusing-02", "confusing-03", "confusing-04"]
    for name in names:
        with TabletopEnv() as env:
            env.load(load_scene(shipped_root() / "confusing" / f"{name}.yaml"), np.random.default_rng(0))
            obs = env.observe()
            gt = env.truth()
        result = similarity_map(obs, observation_reference(obs), "oracle", "tsn", truth=gt)
        hits += result.segments[int(np.argmax(result.scores))].object_id == gt.target_id
    assert hits >= 3, f"the TSN ranked the target first in {hits} of {len(names)} confusing cases"
    res = iosg("scenes", "render", "confusing-01", "--similarity", "tsn", "--out", str(tmp_path / "s.png"))
    assert res.returncode == 0, res.stderr


def test_a_builtin_that_fails_to_load_keeps_its_name_from_plugins(plugin_site, tmp_path):
    """iosg's own entry names are reserved before anything is imported. A broken install (installed metadata
    whose 'tsn' names a module that is missing) makes the built-in fail; the plugin registering 'tsn' is
    still skipped, and asking for 'tsn' says the built-in failed instead of running the plugin."""
    from importlib import metadata

    real = metadata.distribution("iosg").read_text("entry_points.txt")
    line = "tsn = iosg_cli.perception.similarity:TSNSimilarity"
    assert line in real
    dist = tmp_path / "site" / "iosg-0.1.0.dist-info"          # found before the real one on the path
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: iosg\nVersion: 0.1.0\n")
    (dist / "entry_points.txt").write_text(real.replace(line, "tsn = iosg_cli.perception.missing_module:TSN"))
    env = {"PYTHONPATH": os.pathsep.join([str(tmp_path / "site"), str(plugin_site)])}
    res = iosg("plugins", "list", env=env, cwd=tmp_path)       # not the checkout: its metadata would come first
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert any(l.startswith("failed similarity tsn") and "missing_module" in l for l in lines), res.stdout
    assert any(l.startswith("skipped similarity tsn") and "built-in (which failed to load)" in l
               and "clash-iosg-plugin:tsn" in l for l in lines), res.stdout
    code = ("from iosg_cli.errors import IosgError\nfrom iosg_cli.perception import SIMILARITY as S\n"
            "print(S.get('clash-iosg-plugin:tsn').__name__)\ntry:\n    S.get('tsn')\nexcept IosgError as e:\n"
            "    print('refused:', e)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         env={**os.environ, **env})
    assert res.returncode == 0, res.stderr
    first, refused = res.stdout.split("\n", 1)
    assert first == "Impostor"                                  # still selectable by its qualified name
    assert refused.startswith("refused: --similarity: similarity 'tsn'") and "failed to load" in refused, refused
    assert "missing_module" in refused
    res = iosg("scenes", "render", "confusing-01", "--segmenter", "oracle", "--similarity", "tsn",
               "--out", str(tmp_path / "s.png"), env=env, cwd=tmp_path)
    assert res.returncode == 2 and "failed to load" in res.stderr and "Traceback" not in res.stderr
    assert "impostor scored" not in res.stderr and not (tmp_path / "s.png").exists()
