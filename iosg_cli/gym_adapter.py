"""A gymnasium environment over the tabletop (``pip install iosg[gym]``): ``iosg/Tabletop-v0``.

    import gymnasium, iosg_cli.gym_adapter        # importing the module registers the id
    env = gymnasium.make("iosg/Tabletop-v0", scenes="coordination")     # S from the depth segmenter + TSN
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Observations are what a real robot has (heightmaps, the similarity map S, the reference
picture); rewards are labelled from the task and the simulator's truth
(``iosg_cli.tasks.rewards.label_reward``, DESIGN.md "Rewards"), never shown to the policy.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from iosg_cli.errors import IosgError
from iosg_cli.tasks.rewards import label_reward, target_moved, visible_target  # noqa: F401  (re-exported)
from iosg_cli.types import DEFAULT_NUM_ROTATIONS, Action, Primitive

ENV_ID = "iosg/Tabletop-v0"
PRIMITIVES = (Primitive.PUSH, Primitive.GRASP)      # action[0]: 0 push, 1 grasp
RENDER_MODES = ("rgb_array",)
REFERENCE_SIZES = (16, 1024)   # the reference picture's side in pixels (as a scene's reference.size)
RESET_TRIES = 5          # fresh draws before reset gives up on a scene that does not load or starts solved
class ActionError(IosgError, ValueError):
    """An action outside the action space."""


class ArgumentError(IosgError, ValueError):
    """An argument of ``make`` / ``reset`` of the wrong type or out of range (a ValueError: gymnasium.make
    rewrites the message of a TypeError from the constructor)."""


class ClosedError(IosgError, gymnasium.error.ClosedEnvironmentError):
    """``reset``, ``step`` or ``render`` after ``close``."""


class ResetNeededError(IosgError, gymnasium.error.ResetNeeded):
    """``step`` before ``reset``, or after the episode ended."""


# ---------------------------------------------------------------------------- scenes
def resolve_scenes(scenes) -> list:
    """Scenes from a shipped group name ('coordination'), a scene file or folder, a Scene, or a list of them."""
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.scene.schema import Scene
    from iosg_cli.scene.shipped import scene_files

    fix = "give a shipped group name such as 'coordination', scene files or folders, Scene objects, or a list of them"
    if isinstance(scenes, (str, Path, Scene)):
        items = [scenes]
    elif isinstance(scenes, (bytes, bytearray, dict)):
        raise ArgumentError(f"scenes must be a name, a path, a Scene or a list of them, not {type(scenes).__name__} "
                            f"{scenes!r:.80}", source="scenes", fix=fix)
    else:
        try:
            items = list(scenes) if scenes is not None else []
        except TypeError:
            raise ArgumentError(f"scenes must be a name, a path, a Scene or a list of them, not "
                                f"{type(scenes).__name__} {scenes!r}", source="scenes", fix=fix) from None
    found = []
    for item in items:
        if isinstance(item, Scene):
            found.append(item)
        elif isinstance(item, (str, Path)):
            found.extend(load_scene(f) for f in scene_files([str(item)]))
        else:
            raise ArgumentError(f"cannot use {type(item).__name__} {item!r} as a scene", source="scenes", fix=fix)
    if not found:
        raise ArgumentError("no scenes given", source="scenes",
                            fix="give a shipped group name such as 'coordination', scene files or folders")
    return found


def _reference_size(value, default: int) -> int:
    """The reference picture's side: ``value`` if a whole number in ``REFERENCE_SIZES``, ``default`` for None."""
    if value is None:
        return int(default)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ArgumentError(f"reference_size must be a whole number of pixels, not {value!r}",
                            source="reference_size", fix="give e.g. reference_size=64, or None for the scene's")
    if not REFERENCE_SIZES[0] <= value <= REFERENCE_SIZES[1]:
        raise ArgumentError(f"reference_size must be from {REFERENCE_SIZES[0]} to {REFERENCE_SIZES[1]} pixels, "
                            f"not {value}", source="reference_size",
                            fix="give e.g. reference_size=64, or None for the scene's")
    return int(value)


def _bool_entry(action, arr: np.ndarray) -> int | None:
    """The index of the first of an action's 4 entries that is a bool (True is not the integer 1 here), else None."""
    if arr.shape != (4,):
        return None
    if arr.dtype == np.bool_:
        return 0
    entries = action if isinstance(action, (list, tuple)) else arr.tolist() if arr.dtype == object else ()
    return next((k for k, v in enumerate(entries) if isinstance(v, (bool, np.bool_))), None)


def _scene_label(scene) -> str:
    return str(scene.source) if scene.source else scene.name


# ---------------------------------------------------------------------------- the environment
class TabletopGymEnv(gymnasium.Env):
    """``iosg/Tabletop-v0``: one pybullet tabletop behind the gymnasium API.

    Each ``reset(seed=...)`` draws a scene and the simulator's seed from ``np_random`` (the same
    seed gives the same scene and observation); ``options={"scene": index or name}`` picks the
    scene instead. Actions are ``(primitive, r, i, j)``: primitive 0 push / 1 grasp, rotation r of
    K, heightmap row i and column j. ``terminated``: the task succeeded or the target was lost;
    ``truncated``: the motion limit (or a motion the simulator could not be trusted on, info valid False).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 4}

    def __init__(self, scenes: Any = "coordination", task: str | None = None, similarity: str | None = "tsn",
                 segmenter: str = "depth", model: str | None = None, max_motions: int | None = None,
                 render_mode: str | None = None, num_rotations: int = DEFAULT_NUM_ROTATIONS,
                 reference_size: int | None = None, sim_config=None):
        from iosg_cli.perception.pipeline import make_perceiver
        from iosg_cli.tasks.task import TASK_TYPES

        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ArgumentError(f"unknown render mode {render_mode!r}", source="render_mode",
                                fix="give render_mode='rgb_array' or leave it out")
        if task is not None and task not in TASK_TYPES:
            raise ArgumentError(f"unknown task {task!r}", source="task",
                                fix=f"give one of {', '.join(TASK_TYPES)}, or None for each scene's own task")
        if max_motions is not None and (isinstance(max_motions, bool) or not isinstance(max_motions, int)
                                        or max_motions < 1):
            raise ArgumentError(f"max_motions must be a positive whole number, not {max_motions!r}",
                                source="max_motions", fix="give e.g. max_motions=5, or None for the protocol's limit")
        if isinstance(num_rotations, bool) or not isinstance(num_rotations, int) or num_rotations < 1:
            raise ArgumentError(f"num_rotations must be a positive whole number, not {num_rotations!r}",
                                source="num_rotations", fix=f"give e.g. num_rotations={DEFAULT_NUM_ROTATIONS}")
        loaded = resolve_scenes(scenes)
        overrides = {k: v for k, v in (("task", task), ("max_motions", max_motions)) if v is not None}
        self.scenes = [replace(s, **overrides) if overrides else s for s in loaded]
        first = self.scenes[0].workspace
        for s in self.scenes[1:]:
            if s.workspace.shape != first.shape:
                raise IosgError(f"heightmap {s.workspace.shape} differs from {first.shape} of "
                                f"{_scene_label(self.scenes[0])}", source=_scene_label(s), field="workspace",
                                fix="give scenes whose workspaces have the same size and resolution")
        self.render_mode = render_mode
        self.num_rotations = num_rotations
        self.reference_size = _reference_size(reference_size, self.scenes[0].reference.size)
        self.similarity = similarity
        self._perceive = make_perceiver(similarity, segmenter, model)
        rows, cols = first.shape
        depth_high = float(first.z[1] - first.z[0])
        size = self.reference_size
        self.observation_space = spaces.Dict({
            "color": spaces.Box(0, 255, (rows, cols, 3), np.uint8),
            "depth": spaces.Box(0.0, depth_high, (rows, cols), np.float32),
            "similarity": spaces.Box(0.0, 1.0, (rows, cols), np.float32),
            "reference": spaces.Box(0, 255, (size, size, 3), np.uint8),
        })
        self.action_space = spaces.MultiDiscrete([len(PRIMITIVES), num_rotations, rows, cols])
        from iosg_cli.sim.env import TabletopEnv

        self.sim = TabletopEnv(sim_config)
        self._closed = False
        self.push_length = float(self.sim.config.primitives.push_length)
        self._scene = None
        self._task = None
        self._state = None
        self._obs = None
        self._truth = None

    # ------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._check_open("reset")
        if options is not None and not isinstance(options, dict):
            raise ArgumentError(f"options must be a dict, not {type(options).__name__} {options!r}",
                                source="reset", field="options",
                                fix="give options={'scene': index or name}, or leave options out")
        unknown = sorted(str(k) for k in (options or {}) if k != "scene")
        if unknown:
            raise ArgumentError(f"unknown option {unknown[0]!r}", source="reset", field="options",
                                fix="the one option is 'scene': options={'scene': index or name}")
        super().reset(seed=seed)
        chosen = self._pick(options or {})
        problems = []
        for _ in range(RESET_TRIES):
            scene = chosen if chosen is not None else self.scenes[int(self.np_random.integers(len(self.scenes)))]
            sim_seed = int(self.np_random.integers(2 ** 31 - 1))
            obs, truth, task, state = self._load(scene, sim_seed)
            report = self.sim.load_report
            if report is not None and not report.valid:
                problems.append(f"{scene.name} (seed {sim_seed}): " + "; ".join(report.reasons))
            elif state.done:
                problems.append(f"{scene.name} (seed {sim_seed}): {state.reason}")
            else:
                break
        else:
            raise IosgError(f"no usable start in {RESET_TRIES} tries: " + " | ".join(problems), source="scenes",
                            fix="check the scenes with 'iosg check-scene', or give scenes whose targets start hidden "
                                "(exploration) and that settle without anomalies")
        self._scene, self._task, self._state, self._obs, self._truth = scene, task, state, obs, truth
        return self._observation(obs), {"scene": scene.name, "task": task.kind, "sim_seed": sim_seed,
                                        "motion_limit": state.limit, "motions": 0}

    def step(self, action):
        self._check_open("step")
        act = self.to_action(action)
        if self._state is None:
            raise ResetNeededError("step() before reset()", source="step", fix="call reset() first")
        if self._state.done:
            raise ResetNeededError("the episode has ended", source="step", fix="call reset() to start the next one")
        truth_before, depth_before = self._truth, self._obs.heightmaps.depth
        result = self.sim.step(act)
        obs, truth = self._look()
        state = self._task.update(self._state, obs, result, truth)
        reward = label_reward(self._task.kind, act, result, truth_before, truth, depth_before,
                              obs.heightmaps.depth, self.sim.workspace, self.push_length)
        self._state, self._obs, self._truth = state, obs, truth
        terminated = bool(state.done and (state.success or state.reason == "target lost"))
        truncated = bool(state.done and not terminated)
        info = {"success": bool(state.success), "motions": int(state.motions), "grasped": result.grasped,
                "reason": state.reason, "valid": bool(result.valid), "scene": self._scene.name}
        return self._observation(obs), reward, terminated, truncated, info

    def render(self):
        self._check_open("render")
        if self.render_mode != "rgb_array" or self._obs is None:
            return None
        return np.array(self._obs.rgb, dtype=np.uint8, copy=True)

    def close(self):
        """Disconnect the simulator; closing again does nothing, and reset / step / render then raise
        ``ClosedError``."""
        self.sim.close()
        self._closed = True
        super().close()

    def _check_open(self, call: str) -> None:
        if self._closed:
            raise ClosedError(f"{call}() after close()", source=call,
                              fix="make a new environment (gymnasium.make('iosg/Tabletop-v0', ...)); a closed one "
                                  "has no simulator")

    # ------------------------------------------------------------ helpers
    def to_action(self, action) -> Action:
        """An action of the space as ``iosg_cli.types.Action``; anything else raises ``ActionError``."""
        arr = np.asarray(action)
        names = ("primitive", "r", "i", "j")
        k = _bool_entry(action, arr)
        if k is not None:
            raise ActionError(f"{names[k]} = {bool(arr.flat[k])} is a bool, not a whole number (in {action!r})",
                              source="action", field=names[k],
                              fix="give whole numbers (primitive 0 push / 1 grasp), e.g. env.action_space.sample()")
        if arr.shape == (4,) and np.issubdtype(arr.dtype, np.floating) and not np.all(np.isfinite(arr)):
            k = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise ActionError(f"{names[k]} = {arr[k]} is not a finite number (in {action!r})", source="action",
                              field=names[k],
                              fix="give an element of env.action_space, e.g. env.action_space.sample()")
        if arr.shape != (4,) or not (np.issubdtype(arr.dtype, np.integer)
                                     or (np.issubdtype(arr.dtype, np.floating) and np.all(arr == np.round(arr)))):
            raise ActionError(f"expected 4 whole numbers (primitive, r, i, j), got {action!r}", source="action",
                              fix="give an element of env.action_space, e.g. env.action_space.sample()")
        for name, value, n in zip(names, arr.tolist(), self.action_space.nvec):
            if not 0 <= value < n:
                raise ActionError(f"{name} = {int(value)} is outside [0, {int(n) - 1}]", source="action", field=name,
                                  fix="give an element of env.action_space (primitive 0 push / 1 grasp, "
                                      f"r < {self.num_rotations}, i < {int(self.action_space.nvec[2])}, "
                                      f"j < {int(self.action_space.nvec[3])})")
        p, r, i, j = (int(v) for v in arr)
        return Action(PRIMITIVES[p], r, i, j, self.num_rotations)

    def _pick(self, options: dict):
        if "scene" not in options:
            return None
        key = options["scene"]
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool) and 0 <= key < len(self.scenes):
            return self.scenes[int(key)]
        for s in self.scenes:
            if key in (s.name, _scene_label(s)):
                return s
        raise ArgumentError(f"no scene {key!r} among {', '.join(s.name for s in self.scenes)}", source="options",
                            field="scene", fix=f"give an index below {len(self.scenes)} or one of the names listed")

    def _load(self, scene, sim_seed: int):
        from iosg_cli.tasks.task import make_task

        self.sim.reset(scene, sim_seed)
        obs, truth = self._look()
        task = make_task(scene)
        return obs, truth, task, task.start(obs, truth)

    def _look(self):
        """Observe, take the truth of that observation, fill S."""
        obs = self.sim.observe()
        truth = self.sim.truth()
        return self._perceive(obs, truth), truth

    def _observation(self, obs) -> dict:
        space = self.observation_space
        hm = obs.heightmaps
        depth = np.nan_to_num(np.asarray(hm.depth, np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        sim = obs.similarity if obs.similarity is not None else np.zeros(depth.shape, np.float32)
        sim = np.nan_to_num(np.asarray(sim, np.float32), nan=0.0, posinf=1.0, neginf=0.0)
        return {"color": np.array(hm.color, dtype=np.uint8, copy=True),
                "depth": np.clip(depth, 0.0, space["depth"].high.flat[0]).astype(np.float32),
                "similarity": np.clip(sim, 0.0, 1.0).astype(np.float32),
                "reference": self._reference(obs.reference)}

    def _reference(self, picture) -> np.ndarray:
        size = self.reference_size
        if picture is None:
            return np.zeros((size, size, 3), np.uint8)
        picture = np.asarray(picture, np.uint8)
        if picture.shape[:2] != (size, size):
            import cv2

            picture = cv2.resize(picture, (size, size), interpolation=cv2.INTER_AREA)
        return np.array(picture, dtype=np.uint8, copy=True)


def register() -> None:
    """Register ``iosg/Tabletop-v0`` with gymnasium (done on importing this module; safe to repeat)."""
    if ENV_ID not in gymnasium.registry:
        # without gymnasium's passive checker by default: a first reset() that raises (a bad option) leaves it unable
        # to check the first step, which then fails with its own TypeError; gymnasium's check_env passes (tested)
        gymnasium.register(id=ENV_ID, entry_point="iosg_cli.gym_adapter:TabletopGymEnv", disable_env_checker=True)


register()

__all__ = ["TabletopGymEnv", "label_reward", "target_moved", "visible_target", "resolve_scenes", "register",
           "ActionError", "ArgumentError", "ClosedError", "ResetNeededError", "ENV_ID"]
