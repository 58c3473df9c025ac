"""Scanned-object families, plain (untextured) twins, colour-removed training, leave-one-source-out,
eval-tsn's family selection and worst objects, and eval-similarity's scene-level ranking."""

import json
import os
import shutil
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest
import torch

from iosg_cli.data.catalog import (MAX_EXTENT, fit_scale, scanned_catalog, scanned_splits, source_of, urdf_extent,
                                   user_catalog)
from iosg_cli.errors import IosgError
from iosg_cli.evaluation.similarity_eval import rank_target, summarise_rankings, TrialRanking
from iosg_cli.data.dataset import ObjectCrops
from iosg_cli.perception.crops import Crop
from iosg_cli.train.tsn import COLOUR_DROPS, LUMA, colour_neighbour_pick, drop_colour, mean_colours

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.objects import box_folder  # noqa: E402


def iosg(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, cwd=cwd)




@pytest.fixture
def box_family(tmp_path):
    """A YCB-layout folder of seven boxes, one of them 0.40 m long."""
    sizes = [(0.04, 0.05, 0.03), (0.06, 0.03, 0.03), (0.05, 0.05, 0.05), (0.07, 0.04, 0.02), (0.03, 0.03, 0.08),
             (0.05, 0.06, 0.04), (0.40, 0.05, 0.05)]
    return box_folder(tmp_path / "boxes", sizes)


def test_scanned_splits_are_exact_counts_stable_and_by_object():
    names = [f"{k:03d}_object" for k in range(34)]
    splits = scanned_splits(names)
    assert Counter(splits.values()) == {"train": 20, "val": 4, "test": 10}
    assert scanned_splits(list(reversed(names))) == splits          # the order of the folder does not matter
    assert scanned_splits(names[:10]) == {n: s for n, s in scanned_splits(names[:10]).items()}
    assert Counter(scanned_splits(names[:10]).values()) == {"train": 6, "val": 1, "test": 3}


def test_scanned_family_has_plain_twins_clutter_groups_and_fitted_scales(box_family):
    catalog = scanned_catalog(box_family)
    textured = [o for o in catalog if o.family == "ycb"]
    plain = [o for o in catalog if o.family == "ycb-plain"]
    assert len(textured) == len(plain) == 7
    by_name = {o.spec.name: o for o in textured}
    for twin in plain:
        original = by_name[twin.spec.name]
        assert twin.spec.urdf == original.spec.urdf and twin.spec.scale == original.spec.scale
        assert twin.spec.color is not None and twin.spec.texture is None
        assert twin.split == ("untextured" if original.split == "test" else original.split)
        assert twin.clutter_group == f"{twin.split}/ycb-plain" and original.clutter_group == f"{original.split}/ycb"
    long_box = by_name["006_box"]
    assert urdf_extent(long_box.spec.urdf) == pytest.approx(0.40, abs=1e-3)
    assert long_box.spec.scale == pytest.approx(MAX_EXTENT / 0.40, abs=1e-3)
    assert all(o.spec.scale == 1.0 for o in textured if o.spec.name != "006_box")
    assert fit_scale(0.1) == 1.0 and fit_scale(0.5) == pytest.approx(0.4)


def test_scanned_family_refuses_a_folder_too_small(tmp_path, box_family):
    small = tmp_path / "small"
    small.mkdir()
    for sub in sorted(box_family.iterdir())[:3]:
        shutil.copytree(sub, small / sub.name)
    with pytest.raises(IosgError, match="at least 5 objects"):
        scanned_catalog(small)
    with pytest.raises(IosgError, match="not found"):
        scanned_catalog(tmp_path / "missing")


def test_source_of_matches_a_family_and_its_prefix():
    assert source_of("ycb", ("ycb",)) and source_of("ycb-plain", ("ycb",)) and source_of("user:x", ("user",))
    assert not source_of("ycb2", ("ycb",)) and not source_of("blocks", ("ycb",))


def test_gen_data_renders_untextured_objects_plain(tmp_path):
    """The same textured duck, rendered as it comes and painted plain: the plain crops have no yellow."""
    import pybullet_data

    folder = tmp_path / "household"
    (folder / "duck").mkdir(parents=True)
    src = pybullet_data.getDataPath()
    urdf = (open(f"{src}/duck_vhacd.urdf").read()
            .replace('filename="duck.obj"', f'filename="{src}/duck.obj"')
            .replace('filename="duck_vhacd.obj"', f'filename="{src}/duck_vhacd.obj"'))
    (folder / "duck" / "model.urdf").write_text(urdf)
    out = tmp_path / "data"
    for extra in ([], ["--untextured"]):
        res = iosg("gen-data", "--out", str(out), "--objects", str(folder), "--only-objects", "--views", "1",
                   "--refs", "2", *extra)
        assert res.returncode == 0, res.stderr
    index = json.loads((out / "index.json").read_text())
    splits = {e["split"]: e for e in index["objects"]}
    assert set(splits) == {"household", "household-untextured"}
    assert splits["household-untextured"]["family"] == "user:household-untextured"

    def chroma(entry):
        with np.load(out / entry["file"]) as data:
            rgb, mask = data["refs_rgb"].astype(float), data["refs_mask"]
        px = rgb[mask]
        return float((px.max(axis=1) - px.min(axis=1)).mean())

    assert chroma(splits["household"]) > 60          # the duck's texture is yellow
    assert chroma(splits["household-untextured"]) < 20   # painted grey: only shading left
    assert user_catalog(folder, untextured=True)[0].spec.texture is None


def _crops(n, seed):
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(n, 4, 8, 8, generator=g)
    x[:, 3] = torch.rand(n, 8, 8, generator=g) * 2 - 1
    return x


@pytest.mark.parametrize("kind", COLOUR_DROPS)
def test_drop_colour_changes_every_crop_alike_and_keeps_depth(kind):
    views, refs = _crops(6, 1), _crops(2, 2)
    v2, r2 = drop_colour(views, refs, np.random.default_rng(0), kind)
    assert torch.equal(v2[:, 3], views[:, 3]) and torch.equal(r2[:, 3], refs[:, 3])
    assert v2.shape == views.shape and r2.shape == refs.shape
    assert float(v2[:, :3].min()) >= 0 and float(v2[:, :3].max()) <= 1
    rgb = torch.cat([r2, v2])[:, :3]
    if kind == "grey":                                   # greyscale: equal channels
        assert torch.allclose(rgb[:, 0], rgb[:, 1]) and torch.allclose(rgb[:, 1], rgb[:, 2])
    elif kind == "hue":                                 # one hue rotation: luminance kept where nothing clipped
        before = (torch.cat([refs, views])[:, :3] * LUMA[None, :, None, None]).sum(1)
        after = (rgb * LUMA[None, :, None, None]).sum(1)
        unclipped = ((rgb > 0.001) & (rgb < 0.999)).all(1)
        assert torch.allclose(before[unclipped], after[unclipped], atol=1e-4)
    else:                                           # one colour for all: every pixel's chromaticity is the same
        flat = rgb.permute(0, 2, 3, 1).reshape(-1, 3)
        bright = flat[(flat.sum(1) > 0.3) & (flat.max(1).values < 0.999)]
        chromaticity = bright / bright.sum(1, keepdim=True)
        assert float((chromaticity - chromaticity[0]).abs().max()) < 1e-4


def _plain_object(name, rgb):
    mask = np.zeros((8, 8), bool)
    mask[2:6, 2:6] = True
    image = np.zeros((8, 8, 3), np.uint8)
    image[mask] = rgb                                 # outside the mask: black, which must not count
    crop = Crop(image, np.zeros((8, 8), np.float32), mask)
    return ObjectCrops(name, "test", "train", [crop], [crop])


def test_colour_neighbour_episodes_gather_objects_of_one_colour():
    """Hard-negative episodes: an anchor and objects nearest it in mean colour, never far colours."""
    reds = [_plain_object(f"red{k}", (200 + 5 * k, 30, 30)) for k in range(6)]
    others = [_plain_object(f"o{k}", rgb) for k, rgb in enumerate([(30, 200, 30), (30, 30, 200), (220, 220, 220),
                                                                   (20, 20, 20), (200, 200, 30), (30, 200, 200)])]
    objects = reds + others
    colours = mean_colours(objects)
    assert np.allclose(colours[0], np.array([200, 30, 30]) / 255.0, atol=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(40):
        picked = colour_neighbour_pick(colours, 3, rng, pool=1)
        assert len(set(picked.tolist())) == 3
        if picked[0] < 6:                             # a red anchor: its neighbours are the other reds
            assert all(p < 6 for p in picked)
    picked = colour_neighbour_pick(colours, 50, rng)  # more than there are: every object once
    assert sorted(picked.tolist()) == list(range(len(objects)))


def test_rank_target_credits_ties_and_missing_segments():
    assert rank_target(np.array([0.9, 0.2, 0.1]), np.array([True, False, False]))[:2] == (1.0, 1)
    credit, rank, t, other = rank_target(np.array([0.5, 0.9, 0.7]), np.array([True, False, False]))
    assert (credit, rank, t, other) == (0.0, 3, 0.5, 0.9)
    assert rank_target(np.array([0.5, 0.5, 0.5]), np.array([False, True, False]))[:2] == (pytest.approx(1 / 3), 1)
    assert rank_target(np.array([0.4, 0.9]), np.array([True, True]))[:2] == (1.0, 1)   # split target: its best part
    assert rank_target(np.array([0.4, 0.9]), np.array([False, False]))[:2] == (0.0, None)
    rows = [TrialRanking("s", 0, 0, 3, 100, 1, False, 1.0, 1, 0.9, 0.2),
            TrialRanking("s", 1, 0, 3, 100, 0, False, 0.0, None, None, 0.8),
            TrialRanking("s", 2, 0, 0, 3, 0, True, 0.0, None, None, None)]
    summary = summarise_rankings(rows)
    assert summary["ranked"] == 2 and summary["hidden"] == 1 and summary["no_target_segment"] == 1
    assert summary["top1"] == 0.5 and summary["mean_rank"] == 1.0


def test_eval_similarity_oracle_ranks_every_target_first_and_writes_pictures(tmp_path):
    out, pictures = tmp_path / "sim.json", tmp_path / "pictures"
    res = iosg("eval-similarity", "confusing-01", "coordination-02", "--segmenter", "oracle", "--similarity",
               "oracle", "--trials", "2", "--out", str(out), "--pictures", str(pictures))
    assert res.returncode == 0, res.stderr
    report = json.loads(out.read_text())
    assert report["overall"]["ranked"] == 4 and report["overall"]["top1"] == 1.0
    assert report["overall"]["mean_rank"] == 1.0
    assert sorted(p.name for p in pictures.iterdir()) == ["confusing-01.png", "coordination-02.png",
                                                           "iosg-similarity.json"]
    import cv2

    image = cv2.imread(str(pictures / "confusing-01.png"))
    assert image is not None and image.shape[1] > image.shape[0] > 300
    # a second run into the same folder needs --force, and --force replaces only its own pictures
    res = iosg("eval-similarity", "confusing-01", "--segmenter", "oracle", "--similarity", "oracle", "--trials", "1",
               "--out", str(out), "--pictures", str(pictures))
    assert res.returncode == 2 and "--force" in res.stderr
    res = iosg("eval-similarity", "confusing-01", "--segmenter", "oracle", "--similarity", "oracle", "--trials", "1",
               "--out", str(out), "--pictures", str(pictures), "--force")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in pictures.iterdir()) == ["confusing-01.png", "iosg-similarity.json"]
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    res = iosg("eval-similarity", "confusing-01", "--segmenter", "oracle", "--similarity", "oracle", "--trials", "1",
               "--out", str(out), "--pictures", str(mine), "--force")
    assert res.returncode == 2 and (mine / "notes.txt").read_text() == "keep"


def test_eval_similarity_with_a_constant_backend_scores_chance_not_success(tmp_path):
    """A backend that cannot tell segments apart ties everywhere: top-1 is 1/segments, far from 100 %."""
    from iosg_cli.evaluation.similarity_eval import SimilarityEvalConfig, evaluate_similarity
    from iosg_cli.scene.shipped import resolve_shipped

    class Constant:
        name = "constant"

        def score(self, reference, segments):
            return np.full(len(segments), 0.5, np.float32)

    report = evaluate_similarity(resolve_shipped("confusing-01"),
                                 SimilarityEvalConfig(segmenter="oracle", similarity="constant", trials=1),
                                 similarity_backend=Constant())
    trial = report["trials"][0]
    assert trial["rank"] == 1 and report["overall"]["top1"] == pytest.approx(1 / trial["segments"])
    assert report["overall"]["top1"] < 0.2


def test_eval_similarity_names_bad_choices(tmp_path):
    res = iosg("eval-similarity", "confusing-01", "--similarity", "no-such-backend", "--out", str(tmp_path / "o.json"))
    assert res.returncode == 2 and "no-such-backend" in res.stderr
    res = iosg("eval-similarity", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o.json"))
    assert res.returncode == 2 and "missing.yaml" in res.stderr
    assert not (tmp_path / "o.json").exists() and not (tmp_path / "similarity_pictures").exists()


def test_depth_segmenter_gives_a_mottled_fruit_its_own_segment():
    """household-02's plum: its texture shatters it into colour fragments too small to seed; its depth-cut
    region seeds it instead, so the target has a segment of its own (before: none in any trial)."""
    from iosg_cli.evaluation.runner import trial_seed
    from iosg_cli.perception.segmenters import DepthSegmenter
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.scene.shipped import resolve_shipped
    from iosg_cli.sim.env import TabletopEnv

    scene = load_scene(resolve_shipped("household-02")[0])
    with TabletopEnv() as env:
        env.load(scene, np.random.default_rng(trial_seed(0, scene.name, 0)))
        obs, truth = env.observe(), env.truth()
    target = truth.segmentation == truth.target_id
    masks = DepthSegmenter().segment(obs.rgb, obs.depth, obs.camera)
    own = [m for m in masks if np.bincount(truth.segmentation[m][truth.segmentation[m] >= 0]).argmax()
           == truth.target_id]
    assert own, "the plum has no segment of its own"
    assert max((m & target).sum() for m in own) >= 0.8 * target.sum()


def test_merge_fragments_joins_a_checker_but_never_swallows_a_small_part_into_a_whole_segment():
    from iosg_cli.perception.segmenters import merge_fragments

    h, w = 40, 60
    squares = []
    for r in range(2):                         # a 2 x 3 checker of 10 x 10 squares, one surface
        for c in range(3):
            m = np.zeros((h, w), bool)
            m[5 + 10 * r:15 + 10 * r, 5 + 10 * c:15 + 10 * c] = True
            squares.append(m)
    block = np.zeros((h, w), bool)
    block[5:35, 40:58] = True                  # a whole object (540 px) ...
    part = np.zeros((h, w), bool)
    part[25:35, 30:40] = True                  # ... touching a small visible part of another (100 px)
    no_edges = np.zeros((h, w), bool)
    merged = merge_fragments(squares + [block, part], no_edges, fragment_pixels=250)
    sizes = sorted(int(m.sum()) for m in merged)
    assert sizes == [100, 540, 600] or sizes == [540, 700]       # the checker is one segment
    assert any(int(m.sum()) == 540 and not (m & part).any() for m in merged)   # the block did not take the part
    edges = np.zeros((h, w), bool)
    edges[:, 24:26] = True                     # a depth edge between checker columns keeps them apart
    apart = merge_fragments(squares, edges, fragment_pixels=250)
    assert len(apart) == 2 and sorted(int(m.sum()) for m in apart) == [200, 400]
