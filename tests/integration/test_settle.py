"""Settling packed and overlapping scenes: gentle separation, an accurate settle report, untrusted settles."""

from dataclasses import replace

import numpy as np
import pytest

from iosg_cli.evaluation.runner import EvalConfig, run_trial
from iosg_cli.scene.loader import dump_scene
from iosg_cli.scene.schema import JitterSpec, ObjectSpec, Scene
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.sim.objects import COLLISION_MARGIN
from iosg_cli.sim.settle import SettleConfig, separate
from iosg_cli.sim.shapes import DEFAULT_SIZES, watertight_obj

GREY, RED = (0.5, 0.5, 0.5), (1.0, 0.0, 0.0)


def still(objects, name="case") -> Scene:
    """A scene whose objects start exactly where they are written (no per-trial jitter)."""
    return Scene(name=name, objects=objects, jitter=JitterSpec(0.0, 0.0))


def cube_grid(pitch: float, mesh: str | None = None, side: float = 0.05) -> Scene:
    """3 x 3 cubes resting on the table at ``pitch``, the target in the middle (a prior-work classic)."""
    objects = []
    for i in range(3):
        for j in range(3):
            kind = {"mesh": mesh} if mesh else {"shape": "cube", "size": (side, side, side)}
            middle = (i, j) == (1, 1)
            objects.append(ObjectSpec(name="target" if middle else f"cube{i}{j}", color=RED if middle else GREY,
                                      position=(0.5 + (i - 1) * pitch, (j - 1) * pitch, side / 2),
                                      target=middle, **kind))
    return still(objects, f"grid-{pitch}")


def displacements(env: TabletopEnv, scene: Scene) -> dict[str, np.ndarray]:
    return {s.name: np.array(env.pose(env.object_by_name(s.name).body)[0]) - np.array(s.position)
            for s in scene.objects}


@pytest.mark.parametrize("kind", ["shape", "mesh"])
@pytest.mark.parametrize("pitch", [0.050, 0.048])
def test_packed_cube_grid_settles_in_place(tmp_path, kind, pitch):
    mesh = None
    if kind == "mesh":          # as imported scenes bring them: a mesh file of a 5 cm cube
        mesh = tmp_path / "cube.obj"
        mesh.write_text(watertight_obj("cube", (0.05, 0.05, 0.05)))
    scene = cube_grid(pitch, str(mesh) if mesh else None)
    with TabletopEnv() as env:
        report = env.load(scene, np.random.default_rng(0))
        moves = displacements(env, scene)
        x = {s.name: env.pose(env.object_by_name(s.name).body)[0][0] for s in scene.objects}
    dist = {name: float(np.linalg.norm(d)) for name, d in moves.items()}
    assert report.valid and report.moved == [] and report.anomalies == []
    assert max(dist.values()) < 0.005, dist
    assert dist["target"] < 0.001
    if pitch == 0.05:            # exactly in contact: only the collision margins touch (it moved 4 mm before)
        assert report.overlap < 0.0005 and max(dist.values()) < 0.002
    else:                        # 2 mm overlaps: pushed apart by just that much, outwards
        assert report.overlap == pytest.approx(0.002, abs=0.0005)
        assert moves["cube00"][0] < -0.0015 and moves["cube22"][0] > 0.0015
        assert x["target"] - x["cube01"] > 0.0495 and x["cube21"] - x["target"] > 0.0495   # now side by side
    for name, d in moves.items():
        assert abs(d[2]) < 0.001, name           # still resting on the table, not lifted or sunk


def test_objects_sunk_into_the_table_are_lifted_not_launched():
    shapes = ("cube", "cylinder", "cuboid", "arch")
    scene = still([ObjectSpec(name=s, shape=s, color=RED if k == 0 else GREY, target=k == 0,
                              position=(0.40 + 0.2 * (k % 2), -0.08 + 0.16 * (k // 2), DEFAULT_SIZES[s][2] / 2 - 0.002))
                   for k, s in enumerate(shapes)], "sunk")
    with TabletopEnv() as env:
        report = env.load(scene, np.random.default_rng(0))
        for s in scene.objects:
            pos, quat = env.pose(env.object_by_name(s.name).body)
            assert pos[2] == pytest.approx(DEFAULT_SIZES[s.name][2] / 2, abs=0.001), s.name    # resting height
            assert np.linalg.norm(np.array(pos[:2]) - s.position[:2]) < 0.001, s.name
            assert abs(env.p.getEulerFromQuaternion(quat)[0]) < 0.01 and abs(env.p.getEulerFromQuaternion(quat)[1]) < 0.01
        assert report.valid and report.moved == []
        assert report.overlap == pytest.approx(0.002, abs=0.0003) and "table" in report.overlap_pair
        # the same again, watched step by step: the separation lifts them by 2 mm, dynamics stay calm
        for s in scene.objects:
            env.p.resetBasePositionAndOrientation(env.object_by_name(s.name).body, s.position, [0, 0, 0, 1])
        found = separate(env.p, set(env.objects), SettleConfig(), COLLISION_MARGIN)
        assert found.deepest == pytest.approx(0.002, abs=0.0003) and found.remaining == 0.0 and not found.gave_up
        peak_speed, peak_z = 0.0, {}
        for _ in range(120):
            env.p.stepSimulation()
            for body, obj in env.objects.items():
                peak_speed = max(peak_speed, float(np.linalg.norm(env.p.getBaseVelocity(body)[0])))
                peak_z[obj.name] = max(peak_z.get(obj.name, -1.0), env.pose(body)[0][2])
        final_z = {obj.name: env.pose(body)[0][2] for body, obj in env.objects.items()}
    assert peak_speed < 0.02                     # the solver alone pushed them out at 0.06 m/s
    for name, z in peak_z.items():
        assert z < DEFAULT_SIZES[name][2] / 2 + 0.001 and z - final_z[name] < 0.0002, name   # no overshoot


def test_settle_report_lists_exactly_the_objects_that_moved():
    # a and b start 3 cm into each other; c stands alone
    scene = still([ObjectSpec(name="a", shape="cube", color=RED, position=(0.50, 0.0, 0.02), target=True),
                   ObjectSpec(name="b", shape="cube", color=GREY, position=(0.51, 0.0, 0.02)),
                   ObjectSpec(name="c", shape="cube", color=GREY, position=(0.40, 0.12, 0.02))])
    with TabletopEnv() as env:
        report = env.load(scene, np.random.default_rng(0))
        moves = displacements(env, scene)
    reported = dict(report.moved)
    assert set(reported) == {"a", "b"}
    for name in ("a", "b"):          # each moved half the overlap, sideways, and the report says how far
        assert reported[name] == pytest.approx(np.linalg.norm(moves[name]), abs=1e-6)
        assert reported[name] == pytest.approx(0.015, abs=0.003)
    assert moves["a"][0] < -0.01 and moves["b"][0] > 0.01
    # Bullet's depth of a deep box-box overlap is a lower bound (3 cm here)
    assert 0.01 < report.overlap < 0.031 and set(report.overlap_pair) == {"a", "b"}
    assert report.valid


def test_heap_of_cubes_in_one_place_is_invalid_and_says_why():
    scene = still([ObjectSpec(name=f"c{k}", shape="cube", color=RED if k == 0 else GREY, target=k == 0,
                              position=(0.5, 0.0, 0.02)) for k in range(7)], "heap")
    with TabletopEnv() as env:
        report = env.load(scene, np.random.default_rng(0), reference=False)
    assert not report.valid
    kinds = {a.kind for a in report.anomalies if a.invalidates}
    assert {"overlapping", "displaced"} <= kinds
    displaced = [a for a in report.anomalies if a.kind == "displaced"]
    assert all(a.object.startswith("c") and "cm sideways while settling (limit 5.0 cm)" in a.detail for a in displaced)
    assert any("displaced (c" in line for line in report.reasons)


def over_full_scene() -> Scene:
    """40 cubes 1.5 cm into each other near the workspace's edge: settling pushes many out."""
    return still([ObjectSpec(name=f"c{i}_{j}", shape="cube", color=RED if (i, j) == (0, 0) else GREY,
                             target=(i, j) == (0, 0), position=(0.53 + 0.025 * i, -0.05 + 0.025 * j, 0.02))
                  for i in range(8) for j in range(5)], "over-full")


def test_over_full_scene_that_scatters_is_an_invalid_trial(tmp_path):
    path = tmp_path / "over-full.yaml"
    path.write_text(dump_scene(over_full_scene()))
    result = run_trial(str(path), 0, EvalConfig(policy="random"))
    assert not result.valid and not result.success and result.motions == 0
    scattered = [a for a in result.anomalies if a["kind"] == "scattered"]
    assert len(scattered) == 1
    lost = sum(a["kind"] in ("left_workspace", "fell_through", "exploded") for a in result.anomalies)
    assert lost > 4 and f"{lost} of 40 objects left the workspace while settling (limit 4)" == scattered[0]["detail"]


def test_a_few_objects_leaving_is_tolerated_but_counted():
    cfg = SettleConfig()
    assert cfg.lost_limit(10) == 2 and cfg.lost_limit(40) == 4 and cfg.lost_limit(200) == 20
    # at the workspace's edge, two pairs of cubes 2 cm into each other: the outer cube of each is pushed out
    scene = still([ObjectSpec(name="t", shape="cube", color=RED, position=(0.5, 0.0, 0.02), target=True),
                   ObjectSpec(name="in0", shape="cube", color=GREY, position=(0.70, 0.1, 0.02)),
                   ObjectSpec(name="out0", shape="cube", color=GREY, position=(0.72, 0.1, 0.02)),
                   ObjectSpec(name="in1", shape="cube", color=GREY, position=(0.70, -0.1, 0.02)),
                   ObjectSpec(name="out1", shape="cube", color=GREY, position=(0.72, -0.1, 0.02))])
    with TabletopEnv() as env:
        report = env.load(scene, np.random.default_rng(0), reference=False)
        assert env.object_by_name("in0") is not None and env.object_by_name("out0") is None
    assert report.lost == 2 and report.n_objects == 5 and report.valid
    assert sorted(a.object for a in report.anomalies if a.kind == "left_workspace") == ["out0", "out1"]
    assert {name for name, _ in report.moved} == {"in0", "out0", "in1", "out1"}    # removed ones included


NEARLY_CUBIC = (0.0501, 0.0501, 0.05)      # a prior work's cube: 0.1 mm wider than its 5 cm pitch


def watched_load(scene: Scene) -> dict:
    """Load as a trial does; how far each block moved (horizontally) from where it was placed and from
    where the separation left it, and the fastest any block went at any step."""
    separated, peak = {}, [0.0]

    class Watched(TabletopEnv):
        def _separate(self, report):
            super()._separate(report)
            separated.update({o.name: np.array(self.pose(b)[0][:2]) for b, o in self.objects.items()})

    with Watched() as env:
        step = env.p.stepSimulation

        def stepping():
            step()
            peak[0] = max([peak[0]] + [float(np.linalg.norm(env.p.getBaseVelocity(b)[0])) for b in env.objects])

        env.p.stepSimulation = stepping
        report = env.load(scene, np.random.default_rng(0), reference=False)
        rest = {o.name: np.array(env.pose(b)[0][:2]) for b, o in env.objects.items()}
    assert set(rest) == {s.name for s in scene.objects}, report.anomalies
    return {"valid": report.valid and not report.anomalies, "peak": peak[0],
            "placed": max(float(np.linalg.norm(rest[s.name] - s.position[:2])) for s in scene.objects),
            "dynamics": max(float(np.linalg.norm(rest[n] - separated[n])) for n in rest)}


def test_the_prior_works_packed_grid_settles_in_place_in_every_imported_frame(tmp_path):
    """The 3 x 3 grid at 5.0 cm pitch as a GTI case, its block's mesh file turned each of the 24 ways."""
    from iosg_cli.scene.gti_export import _rotated_obj
    from iosg_cli.scene.gti_import import ImportOptions, import_gti_cases, parse_gti_case
    from iosg_cli.scene.mesh_frames import axis_rotations

    meshes, cases = tmp_path / "meshes", []
    meshes.mkdir()
    for r, rot in enumerate(axis_rotations()):
        (meshes / f"cube-{r}.obj").write_text(_rotated_obj(watertight_obj("cuboid", NEARLY_CUBIC), rot.matrix))
        case = tmp_path / f"coordination-{r}.txt"
        case.write_text("".join(f"{'red' if (i, j) == (1, 1) else 'block'} cube-{r}.obj {-0.5 + 0.05 * (i - 1):.2f} "
                                f"{0.05 * (j - 1):.2f} 0.025 0 0 0\n" for i in range(3) for j in range(3)))
        cases.append(parse_gti_case(case))
    imported = import_gti_cases(cases, meshes, ImportOptions())
    worst = {}
    for scene in imported.scenes:
        r = scene.name
        found = watched_load(replace(scene, jitter=JitterSpec(0.0, 0.0)))
        assert found["valid"], r
        worst[r] = found
    # blocks touch with 0.1 mm of overlap: each moves by about the collision margins, slowly
    assert max(w["placed"] for w in worst.values()) < 0.002, worst
    assert max(w["dynamics"] for w in worst.values()) < 0.001 and max(w["peak"] for w in worst.values()) < 0.05


# orientation (index into axis_rotations()) and overlap (mm) pairs sampled from benchmarks/bench_settle.py's sweep
SWEEP_SAMPLE = [(0, 0.1), (5, 0.1), (13, 0.1), (21, 0.05), (2, 0.35), (9, 0.8), (16, 1.25), (23, 1.65),
                (6, 2.0), (19, 2.0), (11, 0.0)]


@pytest.mark.parametrize("kind", ["mesh", "shape"])
def test_packed_grids_of_a_nearly_cubic_block_settle_within_5_mm(tmp_path, kind):
    from iosg_cli.scene.cases import packed_grid
    from iosg_cli.scene.mesh_frames import axis_rotations

    mesh = tmp_path / "cube.obj"
    mesh.write_text(watertight_obj("cuboid", NEARLY_CUBIC))
    for r, overlap in SWEEP_SAMPLE:
        scene = packed_grid(NEARLY_CUBIC, overlap / 1000, axis_rotations()[r].matrix,
                            mesh=str(mesh) if kind == "mesh" else None)
        found = watched_load(scene)
        assert found["valid"], (r, overlap)
        # separating an overlap o shifts a corner block about (o + 1 mm of margins) along x and along y
        assert found["placed"] < 0.005 and found["placed"] < 0.0017 + 1.5 * overlap / 1000, (r, overlap, found)
        assert found["dynamics"] < 0.001 and found["peak"] < 0.05, (r, overlap, found)
