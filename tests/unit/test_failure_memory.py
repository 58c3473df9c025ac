"""The coordinator's memory of motions that failed on an unchanged scene."""

import numpy as np

from iosg_cli.policy.coordinator import best_index
from iosg_cli.policy.failure_memory import FailureMemory, FailureMemoryConfig
from iosg_cli.types import Action, Primitive

K, H, W = 16, 40, 40


def scene(height: float = 0.05) -> np.ndarray:
    depth = np.zeros((H, W), np.float32)
    depth[10:30, 10:30] = height
    return depth


def test_a_push_that_moved_nothing_is_not_chosen_again():
    memory = FailureMemory()
    q = np.zeros((K, H, W), np.float32)
    q[3, 20, 20] = 1.0                       # the best push
    q[3, 20, 23] = 0.9                       # next to it: excluded too
    q[9, 5, 5] = 0.5                         # elsewhere
    depth = scene()
    memory.acted(Action(Primitive.PUSH, 3, 20, 20, K), depth)
    memory.outcome(False)
    memory.observe(depth.copy())             # the scene did not change
    allowed = memory.allowed(Primitive.PUSH, q.shape)
    assert allowed is not None and not allowed[3, 20, 20] and not allowed[2, 20, 20] and not allowed[4, 20, 20]
    assert allowed[5, 20, 20] and allowed[3, 20, 27]      # other rotations and farther pixels stay
    assert best_index(q, allowed) == (9, 5, 5)
    assert memory.allowed(Primitive.GRASP, q.shape) is None   # the grasp head is not affected


def test_a_motion_that_changed_the_scene_clears_the_memory():
    memory = FailureMemory()
    depth = scene()
    memory.acted(Action(Primitive.PUSH, 0, 20, 20, K), depth)
    memory.observe(depth)
    assert memory.allowed(Primitive.PUSH, (K, H, W)) is not None
    memory.acted(Action(Primitive.PUSH, 0, 12, 12, K), depth)
    moved = np.roll(depth, 8, axis=1)        # the block slid 8 pixels
    assert memory.changed(depth, moved)
    memory.observe(moved)
    assert memory.allowed(Primitive.PUSH, (K, H, W)) is None


def test_a_small_change_below_the_threshold_counts_as_no_change():
    memory = FailureMemory(FailureMemoryConfig(changed_pixels=150))
    depth = scene()
    nudged = depth.copy()
    nudged[10:20, 30] = 0.05                 # 10 pixels: sensor noise or a nudge
    assert not memory.changed(depth, nudged)
    holes = depth.copy()
    holes[12:16, 12:16] = np.nan             # 16 pixels of missing depth on the block: not a scene change
    assert not memory.changed(depth, holes)
    assert memory.changed(depth, np.where(np.isnan(depth) | (depth > 0), np.nan, depth))   # the block vanished


def test_a_failed_grasp_is_excluded_at_both_jaw_orientations_and_a_held_one_is_not():
    memory = FailureMemory()
    depth = scene()
    memory.acted(Action(Primitive.GRASP, 2, 15, 15, K), depth)
    memory.outcome(False)                    # nothing held
    memory.observe(depth)
    allowed = memory.allowed(Primitive.GRASP, (K, H, W))
    assert not allowed[2, 15, 15] and not allowed[2 + K // 2, 15, 15] and allowed[6, 15, 15]
    memory.reset()
    memory.acted(Action(Primitive.GRASP, 2, 15, 15, K), depth)
    memory.outcome(True)                     # held an obstacle (removed); the scene may look nearly the same
    memory.observe(depth)
    assert memory.allowed(Primitive.GRASP, (K, H, W)) is None


def test_best_index_falls_back_to_the_whole_map_when_everything_is_excluded():
    q = np.zeros((K, H, W), np.float32)
    q[1, 2, 3] = 1.0
    assert best_index(q, np.zeros((K, H, W), bool)) == (1, 2, 3)
    assert best_index(q, np.zeros((H, W), bool)) == (1, 2, 3)
