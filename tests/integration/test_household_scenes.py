"""Shipped scenes of scanned household objects (YCB): scenes/household/ and confusing-05 / 06.

Each scene loads, settles in place, keeps every object in the workspace and shows the
target partly (its visible camera pixels against the target rendered alone in the same
pose); the confusing ones hold the target's near-duplicates beside it; the copied
objects carry their attribution.
"""

import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from iosg_cli.scene.loader import load_scene
from iosg_cli.scene.shipped import GROUPS, TEST_GROUPS, resolve_shipped, shipped_root, shipped_scene_files
from iosg_cli.sim.env import TabletopEnv

OBJECTS = ("010_potted_meat_can", "014_lemon", "018_plum", "040_large_marker", "054_softball", "056_tennis_ball",
           "058_golf_ball", "072-c_toy_airplane", "072-d_toy_airplane", "072-e_toy_airplane")
OBJECT_FILES = ("model.urdf", "textured.obj", "textured.mtl", "texture_map.jpg", "textured_vhacd.stl")

# scene: (target's object folder, visible camera pixels of the target measured at seed 0). The
# tests ask for 80 % of those pixels and for 40-90 % of the target alone (measured 57-82 %;
# confusing-05: 1166 of 1677, 70 %).
SCENES = {
    "household/household-01": ("014_lemon", 896),
    "household/household-02": ("018_plum", 905),
    "household/household-03": ("056_tennis_ball", 1285),
    "household/household-04": ("010_potted_meat_can", 1721),
    "household/household-05": ("040_large_marker", 561),
    "household/household-06": ("072-d_toy_airplane", 440),
    "confusing/confusing-05": ("056_tennis_ball", 1166),
    "confusing/confusing-06": ("014_lemon", 823),
}
# near-duplicates of each confusing case's target: the same category in another colour or texture
# (balls: a yellow softball with red stitches and a white golf ball beside the tennis ball; round
# fruit-sized objects: a plum and a tennis ball beside the lemon)
NEAR_DUPLICATES = {
    "confusing/confusing-05": ("056_tennis_ball", {"054_softball", "058_golf_ball"}),
    "confusing/confusing-06": ("014_lemon", {"018_plum", "056_tennis_ball"}),
}


def folder(urdf: str | None) -> str | None:
    return Path(urdf).parent.name if urdf else None


def settle(name: str):
    """Load the scene (seed 0), then count the target's camera pixels among the others and alone."""
    scene = load_scene(shipped_root() / f"{name}.yaml")
    with TabletopEnv() as env:
        report = env.load(scene, np.random.default_rng(0))
        env.observe()
        truth = env.truth()
        visible = int((truth.segmentation == truth.target_id).sum())
        poses = {o.name: np.array(env.pose(b)[0]) for b, o in env.objects.items()}
        workspace = env.workspace
        has_reference = env.reference is not None
        for body in [b for b in env.objects if b != truth.target_id]:
            env.remove(body)
        env.observe()
        alone = int((env.truth().segmentation == truth.target_id).sum())
    return scene, report, poses, workspace, visible, alone, has_reference


@pytest.mark.parametrize("name", sorted(SCENES))
def test_scene_settles_in_place_with_the_target_partly_visible(name):
    target_folder, measured = SCENES[name]
    scene, report, poses, workspace, visible, alone, has_reference = settle(name)
    assert scene.task == "coordination"
    assert folder(scene.target().urdf) == target_folder
    ycb = [o for o in scene.objects if o.urdf]
    assert len(ycb) >= 5 and all(folder(o.urdf) in OBJECTS for o in ycb)
    assert report.valid and not report.anomalies, report.reasons or report.anomalies
    assert all(dist < 0.02 for _, dist in report.moved), report.moved     # written as settled: nothing travels
    assert sorted(poses) == sorted(o.name for o in scene.objects)          # none left or fell
    assert all(workspace.contains_xy(p[0], p[1]) for p in poses.values())
    assert has_reference
    assert visible >= 0.8 * measured, (visible, measured)
    assert 0.4 <= visible / alone <= 0.9, (visible, alone)


@pytest.mark.parametrize("name", sorted(NEAR_DUPLICATES))
def test_confusing_cases_hold_near_duplicates_beside_the_target(name):
    scene = load_scene(shipped_root() / f"{name}.yaml")
    target = scene.target()
    target_folder, duplicates = NEAR_DUPLICATES[name]
    assert folder(target.urdf) == target_folder
    twins = [o for o in scene.objects if not o.target and folder(o.urdf) in duplicates]
    assert {folder(o.urdf) for o in twins} == duplicates, [o.name for o in twins]
    near = [o for o in twins if np.linalg.norm(np.subtract(o.position, target.position)[:2]) < 0.12]
    assert len(near) >= 2, [(o.name, o.position) for o in twins]


def test_household_group_is_shipped_but_not_a_test_group():
    assert "household" in GROUPS and "household" not in TEST_GROUPS
    files = resolve_shipped("household")
    assert [f.stem for f in files] == [f"household-0{k}" for k in range(1, 7)]
    assert not any("household" in str(f) for f in shipped_scene_files())
    assert len(shipped_scene_files("confusing")) == 6


def test_scenes_reference_the_copied_objects_by_relative_path():
    for name in SCENES:
        path = shipped_root() / f"{name}.yaml"
        raw = yaml.safe_load(path.read_text())
        for obj in raw["objects"]:
            if "urdf" in obj:
                assert obj["urdf"].startswith("../objects/") and obj["urdf"].endswith("/model.urdf"), obj
                assert (path.parent / obj["urdf"]).resolve().is_file()


def test_copied_objects_carry_their_attribution_and_small_textures():
    objects = shipped_root() / "objects"
    readme = (objects / "README.md").read_text()
    for phrase in ("YCB Object and Model Set", "Calli", "2015", "CC BY 4.0", "elpis-lab/ycb_dataset", "MIT",
                   "1024 x 1024"):
        assert phrase in readme, phrase
    assert sorted(p.name for p in objects.iterdir() if p.is_dir()) == sorted(OBJECTS)
    for name in OBJECTS:
        assert f"`{name}`" in readme, name
        assert sorted(p.name for p in (objects / name).iterdir()) == sorted(OBJECT_FILES), name
        image = cv2.imread(str(objects / name / "texture_map.jpg"))
        assert image is not None and image.shape[:2] == (1024, 1024), name


def test_cli_lists_and_validates_the_household_group(tmp_path):
    run = [sys.executable, "-m", "iosg_cli", "scenes"]
    res = subprocess.run([*run, "validate", "household", "confusing"], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("ok  ") == 6 + 6
    res = subprocess.run([*run, "list", "household"], capture_output=True, text=True, cwd=tmp_path,
                         env={**os.environ, "COLUMNS": "200"})
    assert res.returncode == 0, res.stderr
    assert all(f"household-0{k}" in res.stdout for k in range(1, 7))
