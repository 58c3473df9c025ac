"""The gymnasium adapter: gymnasium's own checker, seeding, rewards in the simulator and on constructed truth."""

import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from iosg_cli.env import MotionOutcome, StepResult
from iosg_cli.errors import IosgError, SceneError
from iosg_cli.geometry import make_action, world_to_pixel
from iosg_cli.gym_adapter import (ENV_ID, ActionError, ArgumentError, ClosedError, TabletopGymEnv, label_reward,
                                  target_moved)
from iosg_cli.scene.schema import ObjectSpec, Scene
from iosg_cli.scene.shipped import shipped_scene_files
from iosg_cli.sim.shapes import DEFAULT_SIZES
from iosg_cli.tasks.features import border_occupancy
from iosg_cli.tasks.rewards import SceneFeatures
from iosg_cli.types import GroundTruth, Workspace

H = W = 224
WS = Workspace()
PUSH_LENGTH = 0.10        # 50 px at 2 mm


def block(name, x, y, target=False, color=(1, 0, 0)):
    return ObjectSpec(name=name, shape="cube", color=color, position=(x, y, DEFAULT_SIZES["cube"][2] / 2 + 0.002),
                      target=target)


def one_block(x=0.5, y=0.0, name="one"):
    return Scene(name=name, objects=[block("block", x, y, target=True)])


# ---------------------------------------------------------------------------- in the simulator
def test_gymnasium_env_checker_passes_without_warnings():
    env = gymnasium.make(ENV_ID, scenes=[one_block()], render_mode="rgb_array")
    try:
        assert env.observation_space["color"].shape == (H, W, 3)
        assert env.observation_space["depth"].shape == (H, W)
        assert float(env.observation_space["depth"].high.max()) == pytest.approx(0.4)
        assert env.observation_space["reference"].shape == (96, 96, 3)
        assert list(env.action_space.nvec) == [2, 16, H, W]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped)
        assert [str(w.message) for w in caught] == []
    finally:
        env.close()


def test_same_seed_gives_the_same_scene_and_observation():
    env = TabletopGymEnv(scenes=[one_block(0.45, -0.05, "left"), one_block(0.55, 0.05, "right")])
    try:
        first, info1 = env.reset(seed=11)
        again, info2 = env.reset(seed=11)
        assert info1 == info2
        for key in first:
            assert np.array_equal(first[key], again[key]), key
        other, info3 = env.reset()                 # no seed: the generator goes on, a new draw
        assert info3["sim_seed"] != info1["sim_seed"]
        picked = {env.reset(seed=s)[1]["scene"] for s in range(6)}
        assert picked == {"left", "right"}
        assert env.reset(options={"scene": "right"})[1]["scene"] == "right"
    finally:
        env.close()


def test_grasp_on_the_target_rewards_one_and_terminates():
    scene = Scene(name="two", objects=[block("block", 0.5, 0.0, target=True),
                                       block("other", 0.62, 0.12, color=(0, 0, 1))])
    env = TabletopGymEnv(scenes=[scene], similarity="oracle", render_mode="rgb_array")
    try:
        obs, info = env.reset(seed=3)
        truth = env.sim.truth()
        visible = truth.seg_heightmap == truth.target_id
        assert visible.sum() > 300
        # the oracle S is 1 on the target's pixels and 0 on the other block's
        assert obs["similarity"][visible].mean() > 0.9
        assert obs["similarity"][truth.seg_heightmap == min(set(truth.object_ids) - {truth.target_id})].max() == 0
        picture = env.render()
        camera = env.sim.camera.info()
        assert picture.dtype == np.uint8 and picture.shape == (camera.height, camera.width, 3)
        assert picture.std() > 0                    # a picture, not a blank
        i, j = world_to_pixel(0.5, 0.0, env.sim.workspace)
        obs, reward, terminated, truncated, info = env.step(np.array([1, 0, i, j]))
        assert (reward, terminated, truncated) == (1.0, True, False)
        assert info == {"success": True, "motions": 1, "grasped": "block", "reason": "target grasped",
                        "valid": True, "scene": "two"}
        assert obs["similarity"].max() == 0         # nothing left to match (the other block is still seen)
        assert (obs["depth"] > 0.02).sum() > 300
        with pytest.raises(IosgError, match="reset"):
            env.step(np.array([1, 0, i, j]))
    finally:
        env.close()


def test_the_motion_limit_truncates():
    env = TabletopGymEnv(scenes=[one_block(0.65, 0.15)], max_motions=1)
    try:
        env.reset(seed=0)
        i, j = world_to_pixel(0.40, -0.10, env.sim.workspace)   # bare table
        _, reward, terminated, truncated, info = env.step([1, 0, i, j])
        assert (reward, terminated, truncated) == (0.0, False, True)
        assert info["reason"] == "motion limit" and info["motions"] == 1 and info["grasped"] is None
    finally:
        env.close()


def test_out_of_range_actions_raise_a_clear_error():
    env = TabletopGymEnv(scenes=[one_block()])
    try:
        for action, field, text in [([1, 16, 0, 0], "r", "r = 16 is outside [0, 15]"),
                                    ([2, 0, 0, 0], "primitive", "primitive = 2 is outside [0, 1]"),
                                    ([0, 0, 224, 0], "i", "i = 224 is outside [0, 223]"),
                                    ([0, 0, 0, -1], "j", "j = -1 is outside [0, 223]")]:
            with pytest.raises(ActionError) as err:
                env.step(np.array(action))
            assert err.value.field == field and text in str(err.value) and "action_space" in err.value.fix
        for action in ([1, 0, 0], [1.5, 0, 0, 0], "grasp"):
            with pytest.raises(ActionError, match="4 whole numbers"):
                env.step(action)
        with pytest.raises(IosgError, match="reset"):
            env.step([1, 0, 10, 10])
        assert isinstance(ActionError("x"), ValueError)
    finally:
        env.close()


def test_a_closed_env_and_bad_arguments_raise_gymnasium_style_errors():
    env = gymnasium.make(ENV_ID, scenes=[one_block()], similarity=None)
    with pytest.raises(ArgumentError, match=r"reset: options: options must be a dict, not list \['scene'\]") as err:
        env.reset(options=["scene"])
    assert "options={'scene': index or name}" in err.value.fix
    env.reset(seed=0)
    for action, field, text in [([0, np.inf, 1, 1], "r", "r = inf is not a finite number"),
                                ([np.nan, 0, 1, 1], "primitive", "primitive = nan is not a finite number"),
                                ([0, 0, -np.inf, 1], "i", "i = -inf is not a finite number"),
                                ([0, 1e20, 1, 1], "r", "r = 100000000000000000000 is outside [0, 15]")]:
        with pytest.raises(ActionError) as err:
            env.step(np.array(action))
        assert err.value.field == field and text in str(err.value) and "action_space" in err.value.fix
    env.close()
    env.close()                                                  # closing twice is harmless
    for call in (lambda: env.step([1, 0, 10, 10]), lambda: env.reset(seed=1)):
        with pytest.raises(gymnasium.error.ClosedEnvironmentError, match=r"after close\(\)") as err:
            call()
        assert isinstance(err.value, ClosedError) and "make a new environment" in err.value.fix
    bare = TabletopGymEnv(scenes=[one_block()], similarity=None)
    with pytest.raises(gymnasium.error.ResetNeeded, match=r"step\(\) before reset\(\)"):
        bare.step([1, 0, 10, 10])
    bare.close()
    for kwargs, text in [({"scenes": 5}, "scenes: scenes must be a name, a path, a Scene or a list of them, not int 5"),
                         ({"scenes": [one_block(), 3]}, "scenes: cannot use int 3 as a scene"),
                         ({"reference_size": -3}, "reference_size: reference_size must be from 16 to 1024 pixels, "
                                                  "not -3"),
                         ({"reference_size": 2.5}, "reference_size: reference_size must be a whole number of pixels, "
                                                  "not 2.5")]:
        with pytest.raises(ArgumentError) as err:
            gymnasium.make(ENV_ID, **{"scenes": [one_block()], "similarity": None, **kwargs})
        assert str(err.value).startswith(text) and "fix:" in str(err.value) and "raised from" not in str(err.value)
        assert isinstance(err.value, ValueError)


def test_a_step_after_a_first_reset_that_raised_works():
    env = gymnasium.make(ENV_ID, scenes=[one_block()], similarity=None)
    try:
        with pytest.raises(ArgumentError, match="no scene 5 among one") as err:
            env.reset(options={"scene": 5})                  # a first reset refused: the env is still usable
        assert isinstance(err.value, ValueError) and err.value.field == "scene"
        env.reset(seed=0, options={"scene": 0})
        obs, reward, terminated, truncated, info = env.step(np.array([0, 0, 10, 10]))
        assert obs["depth"].shape == (H, W) and info["motions"] == 1
    finally:
        env.close()


def test_render_after_close_raises_the_closed_env_error():
    for env in (gymnasium.make(ENV_ID, scenes=[one_block()], similarity=None, render_mode="rgb_array"),
                TabletopGymEnv(scenes=[one_block()], similarity=None, render_mode="rgb_array")):
        env.reset(seed=0)
        assert env.render().shape[2] == 3
        env.close()
        with pytest.raises(gymnasium.error.ClosedEnvironmentError, match=r"render\(\) after close\(\)") as err:
            env.render()
        assert isinstance(err.value, ClosedError) and "make a new environment" in err.value.fix


def test_a_bool_in_an_action_is_refused():
    env = TabletopGymEnv(scenes=[one_block()], similarity=None)
    try:
        env.reset(seed=0)
        for action, field, text in [((True, 0, 10, 10), "primitive", "primitive = True is a bool"),
                                    ([1, 0, False, 10], "i", "i = False is a bool"),
                                    ([1, np.True_, 10, 10], "r", "r = True is a bool"),
                                    (np.array([True, False, True, True]), "primitive", "primitive = True is a bool")]:
            with pytest.raises(ActionError) as err:
                env.step(action)
            assert err.value.field == field and text in str(err.value) and "whole numbers" in err.value.fix
        _, _, _, _, info = env.step([1, 0, 10, 10])                # the same action in integers is taken
        assert info["motions"] == 1
    finally:
        env.close()


def test_more_bad_arguments_raise_argument_errors():
    for kwargs, text in [({"scenes": b"coordination-01"}, "scenes: scenes must be a name, a path, a Scene or a list "
                                                         "of them, not bytes b'coordination-01'"),
                         ({"num_rotations": 0}, "num_rotations: num_rotations must be a positive whole number"),
                         ({"max_motions": 0}, "max_motions: max_motions must be a positive whole number"),
                         ({"task": "stacking"}, "task: unknown task 'stacking'")]:
        with pytest.raises(ArgumentError) as err:
            TabletopGymEnv(**{"scenes": [one_block()], "similarity": None, **kwargs})
        assert str(err.value).startswith(text) and isinstance(err.value, ValueError)
    env = TabletopGymEnv(scenes=[one_block()], similarity=None)
    try:
        with pytest.raises(ArgumentError, match="reset: options: unknown option 'scnee'") as err:
            env.reset(options={"scnee": 0})
        assert "options={'scene': index or name}" in err.value.fix
    finally:
        env.close()


def test_scenes_resolve_from_shipped_names_and_options_are_checked(tmp_path):
    env = TabletopGymEnv(scenes="coordination", task="search-and-grasp", similarity=None)
    try:
        assert [s.name for s in env.scenes] == [p.stem for p in shipped_scene_files("coordination")]
        assert {s.task for s in env.scenes} == {"search-and-grasp"}
        assert env.scenes[0].motion_limit() == 15
    finally:
        env.close()
    with pytest.raises(SceneError, match="no scene file matches"):
        TabletopGymEnv(scenes=str(tmp_path / "missing.yaml"))
    with pytest.raises(IosgError, match="unknown task"):
        TabletopGymEnv(scenes=[one_block()], task="stacking")
    with pytest.raises(IosgError, match="render mode"):
        TabletopGymEnv(scenes=[one_block()], render_mode="human")
    coarse = Scene(name="coarse", objects=one_block().objects, workspace=Workspace(resolution=0.004))
    with pytest.raises(IosgError, match="same size and resolution") as err:
        TabletopGymEnv(scenes=[one_block(), coarse])
    assert err.value.source == "coarse" and err.value.field == "workspace"


def test_make_by_module_path_registers_in_a_fresh_interpreter():
    code = ("import gymnasium, sys; env = gymnasium.make('iosg_cli.gym_adapter:iosg/Tabletop-v0', "
            "scenes='coordination'); print(env.action_space, env.observation_space['depth'].shape); env.close()")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "MultiDiscrete([  2  16 224 224])" in done.stdout and "(224, 224)" in done.stdout


# ---------------------------------------------------------------------------- label_reward (no simulator)
def truth_with(target_rows=(100, 120), target_cols=(100, 120), others=(), footprint=None):
    """A GroundTruth with the target (id 1) visible on a rectangle and other objects (id, rows, cols) over it."""
    seg = np.full((H, W), -1, np.int64)
    seg[slice(*target_rows), slice(*target_cols)] = 1
    depth = np.zeros((H, W), np.float32)
    depth[seg == 1] = 0.04
    for oid, rows, cols in others:
        seg[slice(*rows), slice(*cols)] = oid
        depth[slice(*rows), slice(*cols)] = 0.05
    if footprint is None:
        footprint = np.zeros((H, W), bool)
        footprint[slice(*target_rows), slice(*target_cols)] = True
    return GroundTruth(segmentation=seg, seg_heightmap=seg, target_id=1, target_footprint=footprint,
                       object_ids=[1, *(o[0] for o in others)]), depth


def result_of(action, grasped_target=False):
    return StepResult(action, MotionOutcome(action.primitive.value, np.zeros(3), np.zeros(3)),
                      grasped="block" if grasped_target else None, grasped_target=grasped_target)


def reward(kind, action, before, after, grasped_target=False):
    return label_reward(kind, action, result_of(action, grasped_target), before[0], after[0], before[1], after[1],
                        WS, PUSH_LENGTH)


def test_grasp_reward_cases():
    hidden_top = truth_with(others=[(2, (100, 105), (100, 120))])     # rows 100-104 of the target covered
    plain = truth_with()
    gone = truth_with(target_rows=(0, 0))
    gone[0].target_id = None
    assert reward("coordination", make_action("grasp", 0, 20, 20), plain, gone, grasped_target=True) == 1.0
    assert reward("coordination", make_action("grasp", 0, 110, 110), plain, plain) == 0.5
    knocked = truth_with(target_cols=(150, 170))                         # the failed grasp pushed it away
    assert reward("coordination", make_action("grasp", 0, 110, 110), plain, knocked) == 0.5
    assert reward("search-and-grasp", make_action("grasp", 3, 119, 100), plain, plain) == 0.5
    assert reward("coordination", make_action("grasp", 0, 120, 110), plain, plain) == 0.0    # just outside
    # under another object: in the footprint but not in the visible mask
    assert reward("coordination", make_action("grasp", 0, 102, 110), hidden_top, hidden_top) == 0.0


def test_push_reward_cases():
    crowded = truth_with(others=[(2, (120, 130), (95, 125))])       # fills the ring's lower side
    free = truth_with()
    rb_before = border_occupancy(crowded[0].seg_heightmap == 1, crowded[1])[0]
    rb_after = border_occupancy(free[0].seg_heightmap == 1, free[1])[0]
    assert rb_before - rb_after >= 0.1
    # the push at row 125 passes below the target (rows 100-119)
    assert reward("coordination", make_action("push", 0, 125, 60), crowded, free) == 0.5
    nan_depth = crowded[1].copy()
    nan_depth[:5] = np.nan
    assert reward("coordination", make_action("push", 0, 125, 60), (crowded[0], nan_depth), free) == 0.5

    shifted = truth_with(target_cols=(103, 123))                    # moved 3 px to the right
    nudged = truth_with(target_cols=(101, 121))                     # moved 1 px
    assert reward("coordination", make_action("push", 0, 110, 60), free, shifted) == 0.25    # crosses, moved
    assert reward("coordination", make_action("push", 0, 110, 60), free, nudged) == 0.0      # crosses, still
    assert reward("coordination", make_action("push", 0, 30, 60), free, shifted) == 0.0      # misses, moved
    assert reward("coordination", make_action("push", 0, 110, 40), free, shifted) == 0.0     # stops 10 px short
    # the path is judged against the target mask before the push, wherever the target went
    far = truth_with(target_cols=(140, 160))
    assert reward("coordination", make_action("push", 0, 110, 60), free, far) == 0.25
    # r = 4 pushes along +rows (theta = pi/2): from row 60 it reaches the target, along +cols it does not
    assert reward("coordination", make_action("push", 4, 60, 110), free, shifted) == 0.25
    assert reward("coordination", make_action("push", 0, 60, 110), free, shifted) == 0.0
    # the visible area changing by 20 px counts as moving, even with the centroid in place
    trimmed = truth_with()
    trimmed[0].seg_heightmap[100, 105:115] = -1
    trimmed[0].seg_heightmap[119, 105:115] = -1
    assert reward("coordination", make_action("push", 0, 110, 60), free, trimmed) == 0.25


def test_target_moved_thresholds():
    def feats(px, centre):
        return SceneFeatures(px, 0, 0.0, 0.0, centre)

    assert not target_moved(feats(400, (110.0, 110.0)), feats(400, (110.0, 111.9)))
    assert target_moved(feats(400, (110.0, 110.0)), feats(400, (110.0, 112.0)))
    assert not target_moved(feats(400, (110.0, 110.0)), feats(381, (110.0, 110.0)))
    assert target_moved(feats(400, (110.0, 110.0)), feats(380, (110.0, 110.0)))
    assert not target_moved(feats(10, (5.0, 5.0)), feats(0, None))


def test_exploration_reward_cases():
    half_hidden = truth_with(others=[(2, (100, 110), (100, 120))])           # 200 px visible
    uncovered = truth_with()                                                   # 400 px visible
    two_on_top = truth_with(others=[(2, (100, 103), (100, 110)), (3, (100, 103), (110, 120))])
    one_on_top = truth_with(others=[(2, (100, 103), (100, 120))])             # same visible area, one object fewer
    assert reward("exploration", make_action("grasp", 0, 105, 110), half_hidden, uncovered) == 0.5
    assert reward("exploration", make_action("push", 0, 110, 60), uncovered, uncovered) == 0.5   # crosses it
    assert reward("exploration", make_action("push", 0, 30, 60), two_on_top, one_on_top) == 0.25
    assert reward("exploration", make_action("push", 0, 30, 60), one_on_top, one_on_top) == 0.0
    with pytest.raises(ValueError, match="unknown task kind"):
        reward("stacking", make_action("push", 0, 30, 60), uncovered, uncovered)
