"""Scene loading, ground truth and task rules in the simulator."""

import numpy as np

from iosg_cli.evaluation.runner import EvalConfig, run_trial
from iosg_cli.scene.loader import load_scene
from iosg_cli.scene.schema import ObjectSpec, Scene
from iosg_cli.scene.shipped import shipped_root
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.tasks import make_task
from iosg_cli.tasks.features import visibility_threshold


def test_generator_scene_drops_every_object_inside_the_workspace():
    scene = load_scene(shipped_root() / "training" / "blocks-10.yaml")
    with TabletopEnv() as env:
        report = env.load(scene, np.random.default_rng(1))
        assert report.valid
        names = sorted(o.name for o in env.objects.values())
        assert len(names) + len([a for a in report.anomalies if a.kind == "left_workspace"]) == 10
        assert env.target is not None and env.target.name == "target0"
        for obj in env.objects.values():
            x, y, z = env.pose(obj.body)[0]
            assert env.workspace.contains_xy(x, y) and -0.01 < z < 0.2


def test_exploration_case_starts_hidden_with_a_limit_from_clusters():
    scene = load_scene(shipped_root() / "exploration" / "exploration-01.yaml")
    with TabletopEnv() as env:
        env.load(scene, np.random.default_rng(0))
        obs = env.observe()
        gt = env.truth()
        truth = gt
        assert (truth.seg_heightmap == truth.target_id).sum() == 0
        assert truth.target_footprint.sum() > visibility_threshold(obs.workspace)
        state = make_task(scene).start(obs)
    assert not state.done and state.n_cluster >= 2 and state.limit == 2 * state.n_cluster - 1


def test_reference_image_shows_the_target_alone():
    scene = Scene(name="ref", objects=[ObjectSpec(name="t", shape="cylinder", color=(0.0, 0.0, 1.0),
                                                  position=(0.5, 0.0, 0.03), target=True)])
    with TabletopEnv() as env:
        env.load(scene, np.random.default_rng(0))
        ref = env.observe().reference
    assert ref.shape == (96, 96, 3)
    blue = (ref[..., 2] > 150) & (ref[..., 0] < 60)
    assert 0.15 < blue.mean() < 0.9


def test_interpenetrating_objects_are_reported_when_settling():
    scene = Scene(name="clash", objects=[
        ObjectSpec(name="a", shape="cube", color=(1, 0, 0), position=(0.5, 0.0, 0.02), target=True),
        ObjectSpec(name="b", shape="cube", color=(0.5, 0.5, 0.5), position=(0.51, 0.0, 0.02))])
    scene.jitter.position = scene.jitter.yaw = 0.0
    with TabletopEnv() as env:
        report = env.load(scene, np.random.default_rng(0))
    assert {name for name, dist in report.moved} & {"a", "b"}
    assert all(dist > 0.01 for _, dist in report.moved)


def test_coordination_trial_on_an_isolated_target_succeeds_in_one_grasp(tmp_path):
    path = tmp_path / "alone.yaml"
    path.write_text("name: alone\ntask: coordination\nobjects:\n"
                    "  - {name: t, shape: cuboid, color: green, position: [0.52, 0.03, 0.016], target: true}\n")
    result = run_trial(str(path), 0, EvalConfig(policy="heuristic"))
    assert result.success and result.motions == 1 and result.grasps == 1 and result.valid
    random_result = run_trial(str(path), 0, EvalConfig(policy="random"))
    # a trial ends on success or at the 5-motion limit, and every motion is recorded
    assert random_result.valid and (random_result.success or random_result.motions == 5)
    assert random_result.motions == len(random_result.steps)


def test_pybullet_data_objects_and_textures(tmp_path):
    path = tmp_path / "mixed.yaml"
    path.write_text("""
name: mixed
objects:
  - {name: mug, urdf: "pybullet_data:objects/mug.urdf", position: [0.40, 0.10, 0.05], target: true}
  - {name: blob, urdf: "pybullet_data:random_urdfs/000/000.urdf", position: [0.60, -0.10, 0.05], color: green}
  - name: striped
    shape: cuboid
    size: [0.09, 0.06, 0.03]
    position: [0.5, 0.0, 0.016]
    texture: {kind: checker, colors: [red, white], scale: 4}
""")
    scene = load_scene(path)
    with TabletopEnv() as env:
        report = env.load(scene, np.random.default_rng(0))
        assert report.valid
        obs = env.observe()
        gt = env.truth()
        seg = gt.seg_heightmap
        bodies = {o.name: o.body for o in env.objects.values()}
    assert (seg == bodies["mug"]).sum() > 150 and (seg == bodies["blob"]).sum() > 50
    assert gt.target_footprint.sum() >= (seg == bodies["mug"]).sum() * 0.9
    pixels = obs.heightmaps.color[seg == bodies["striped"]].astype(int)
    reddish = (pixels[:, 0] > 150) & (pixels[:, 1] < 100)
    whitish = pixels.min(axis=1) > 150
    assert reddish.mean() > 0.2 and whitish.mean() > 0.2      # both checker colours are seen
    blob = obs.heightmaps.color[seg == bodies["blob"]].astype(int)
    assert (blob[:, 1] > blob[:, 0] + 40).mean() > 0.5       # recoloured green
