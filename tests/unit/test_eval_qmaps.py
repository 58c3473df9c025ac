"""iosg eval-qmaps: Q-map ranking metrics from simulated tries, the report, the pictures, refused input."""

from types import SimpleNamespace

import numpy as np
import pytest

from iosg_cli.evaluation.qmaps import (QmapEvalConfig, candidate_tries, evaluate_qmaps, qmap_metrics, qmap_picture,
                                       ranking_auc)
from tests.support.cli import iosg, strict_loads

SCENE = "coordination-01"


def grasp(q, held, rank=None, source="best", on_target=True):
    return {"primitive": "grasp", "source": source, "rank": rank, "q": q, "held_target": held, "held": held,
            "reward": 1.0 if held else 0.0, "on_target": on_target, "r": 0, "i": 10, "j": 10}


def push(q, reward, rank=0):
    return {"primitive": "push", "source": "push", "rank": rank, "q": q, "held_target": False, "held": False,
            "reward": reward, "on_target": False, "r": 0, "i": 20, "j": 20}


def state(*tries):
    return {"valid": True, "tries": list(tries)}


def test_grasp_auc_is_one_when_q_orders_the_outcomes_and_zero_reversed():
    outcomes = [True, True, False, False, False]
    qs = [0.9, 0.8, 0.5, 0.3, 0.1]
    perfect = [state(*[grasp(q, held, k) for k, (q, held) in enumerate(zip(qs, outcomes))])]
    reversed_ = [state(*[grasp(q, not held, k) for k, (q, held) in enumerate(zip(qs, outcomes))])]
    assert qmap_metrics(perfect)["grasp_auc"] == pytest.approx(1.0)
    assert qmap_metrics(reversed_)["grasp_auc"] == pytest.approx(0.0)
    assert ranking_auc([0.5, 0.5, 0.5, 0.5], [1, 0, 1, 0]) == pytest.approx(0.5)   # a constant Q ranks nothing
    assert ranking_auc([0.9, 0.1], [1, 1]) is None and ranking_auc([0.3], [0]) is None   # one class, one try


def test_top1_rates_count_states_and_graspable_states():
    states = [
        state(grasp(0.9, True, 0), grasp(0.2, False, 1)),                        # top held
        state(grasp(0.9, False, 0), grasp(0.8, True, 1)),                        # another held: graspable, top failed
        state(grasp(0.9, False, 0, on_target=False), grasp(0.1, False, 1),       # none held: not graspable
              grasp(0.5, False, 0, source="oracle")),
        {"valid": False, "tries": [], "reason": "invalid scene"},                # not counted
    ]
    m = qmap_metrics(states)
    assert m["states"] == 3 and m["invalid_states"] == 1 and m["grasp_tries"] == 7 and m["held"] == 2
    assert m["top1_success"] == pytest.approx(1 / 3)
    assert m["graspable_states"] == 2 and m["top1_success_graspable"] == pytest.approx(0.5)
    assert m["top1_on_target"] == pytest.approx(2 / 3)
    assert m["topn_success"] == pytest.approx(2 / 3)
    assert m["push_auc"] is None and m["push_tries"] == 0


def test_push_auc_labels_pushes_by_positive_reward():
    m = qmap_metrics([state(grasp(0.5, False, 0), push(0.7, 0.5, 0), push(0.4, 0.25, 1), push(0.2, 0.0, 2))])
    assert m["push_auc"] == pytest.approx(1.0) and m["push_positive"] == 2 and m["grasp_auc"] is None
    m = qmap_metrics([state(push(0.2, 0.5, 0), push(0.7, 0.0, 1))])
    assert m["push_auc"] == pytest.approx(0.0)


def test_candidates_start_at_the_executed_grasp_and_lie_apart():
    from iosg_cli.policy.coordinator import best_index
    from iosg_cli.types import Action, Primitive

    K, H, W = 4, 32, 32
    rng = np.random.default_rng(0)
    q_grasp = rng.uniform(0, 0.5, (K, H, W)).astype(np.float32)
    q_push = rng.uniform(0, 0.5, (K, H, W)).astype(np.float32)
    q_grasp[2, 5, 5] = 3.0          # on the table: not a grasp candidate
    q_grasp[1, 16, 16], q_grasp[3, 17, 16], q_grasp[0, 24, 10] = 2.0, 1.9, 1.5
    depth = np.zeros((H, W), np.float32)
    depth[10:28, 8:26] = 0.03
    d = SimpleNamespace(q_grasp=q_grasp, q_push=q_push, grasp=best_index(q_grasp, depth > 0.01),
                        push=best_index(q_push))
    oracle = [Action(Primitive.GRASP, 0, 12, 12, K)]
    cands = candidate_tries(d, depth, QmapEvalConfig(tries=3, pushes=2, min_distance_px=4), oracle)
    grasps = [(a, s, k) for a, s, k in cands if s == "best"]
    assert [(a.r, a.i, a.j) for a, _, _ in grasps][:2] == [(1, 16, 16), (0, 24, 10)] and len(grasps) == 3
    assert d.grasp == (1, 16, 16) and all(depth[a.i, a.j] > 0.01 for a, _, _ in grasps)
    for x, (a, _, _) in enumerate(grasps):
        for b, _, _ in grasps[x + 1:]:
            assert (a.i - b.i) ** 2 + (a.j - b.j) ** 2 >= 16
    assert [s for _, s, _ in cands] == ["best"] * 3 + ["oracle"] + ["push"] * 2
    pushes = [a for a, s, _ in cands if s == "push"]
    assert all(a.primitive == Primitive.PUSH for a in pushes) and (pushes[0].r, pushes[0].i, pushes[0].j) == d.push


def test_picture_marks_held_green_and_failed_red():
    K, H, W = 4, 40, 40
    q = np.zeros((K, H, W), np.float32)
    q[0, 20, 20] = 1.0
    tries = [grasp(1.0, True, 0) | {"i": 10, "j": 10}, grasp(0.5, False, 1) | {"i": 30, "j": 30},
             push(0.3, 0.0) | {"i": 5, "j": 30}]
    img = qmap_picture(np.full((H, W, 3), 128, np.uint8), q, q, tries, push_length_px=8.0, title="t", scale=4)
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[1] >= 2 * 4 * W
    top = 24 + 22                                        # title and panel header rows
    assert tuple(img[top + 10 * 4 + 2 + 4, 10 * 4 + 2 + 4]) == (40, 230, 40)     # inside the held grasp's dot
    assert tuple(img[top + 30 * 4 + 2 + 2, 30 * 4 + 2 + 2]) == (240, 40, 40)    # inside the failed one's


@pytest.fixture(scope="module")
def shipped_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("qmaps")
    out, pictures = folder / "q.json", folder / "pics"
    res = iosg("eval-qmaps", SCENE, "--model", "zoo:coordination-default", "--tries", "2", "--trials", "1",
               "--out", str(out), "--pictures", str(pictures))
    return res, out, pictures


def test_cli_reports_the_shipped_model_with_tries_and_pictures(shipped_run):
    from iosg_cli.evaluation.runner import trial_seed

    res, out, pictures = shipped_run
    assert res.returncode == 0, res.stderr
    assert "overall" in res.stdout and "grasp AUC" in res.stdout
    report = strict_loads(out.read_text())
    assert {"model", "settings", "overall", "scenes", "states"} <= set(report)
    assert report["model"] == "zoo:coordination-default" and report["settings"]["tries"] == 2
    assert report["settings"]["similarity"] == "tsn" and report["settings"]["segmenter"] == "depth"
    assert list(report["scenes"]) == [SCENE] and len(report["states"]) == 1
    st = report["states"][0]
    assert st["valid"] and st["trial"] == 0 and st["seed"] == trial_seed(0, SCENE, 0)    # eval's trial 0
    sources = [t["source"] for t in st["tries"]]
    assert sources.count("best") == 2 and sources.count("push") == 2 and 1 <= sources.count("oracle") <= 4
    best = [t for t in st["tries"] if t["source"] == "best"]
    assert [t["rank"] for t in best] == [0, 1] and best[0]["q"] >= best[1]["q"]
    assert [best[0]["r"], best[0]["i"], best[0]["j"]] == st["grasp"]
    assert 0.0 <= st["p_c"] <= 1.0
    for t in st["tries"]:
        assert t["reward"] in (0.0, 0.25, 0.5, 1.0) and np.isfinite(t["q"])
        assert t["held_target"] == (t["primitive"] == "grasp" and t["reward"] == 1.0)
    m = report["overall"]
    assert m == {k: v for k, v in report["scenes"][SCENE].items() if k != "file"}
    assert m["states"] == 1 and m["grasp_tries"] == len(best) + sources.count("oracle") and m["push_tries"] == 2
    for key in ("top1_success", "top1_success_graspable", "top1_on_target", "grasp_auc", "push_auc"):
        assert m[key] is None or 0.0 <= m[key] <= 1.0
    assert m["top1_success"] == float(best[0]["held_target"])
    assert (m["grasp_auc"] is None) == (m["held"] in (0, m["grasp_tries"]))
    png = pictures / SCENE / "trial_000.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and st["picture"] == f"{SCENE}/trial_000.png"
    assert [p.name for p in pictures.parent.iterdir() if p.name.startswith(".")] == []   # no temporary left


@pytest.mark.parametrize("args,words", [
    (["--tries", "0"], ["--tries", "1 or more"]),
    (["--trials", "0"], ["--trials", "1 or more"]),
    (["--pushes", "-1"], ["--pushes"]),
    (["--model", "{tmp}/no-such-bundle"], ["no-such-bundle"]),
    (["--model", "zoo:no-such-model"], ["no-such-model"]),
    (["--variant", "vpg"], ["--variant", "iosg"]),
    (["--similarity", "nope"], ["nope"]),
])
def test_bad_input_is_refused_before_anything_is_written(tmp_path, args, words):
    out = tmp_path / "q.json"
    res = iosg("eval-qmaps", SCENE, *[a.replace("{tmp}", str(tmp_path)) for a in args], "--out", str(out))
    assert res.returncode != 0 and "Traceback" not in res.stderr
    assert all(w in res.stderr for w in words), res.stderr
    assert not out.exists()


def test_unknown_scene_output_over_input_and_used_pictures_folder_are_refused(tmp_path):
    from iosg_cli.scene.shipped import resolve_shipped

    res = iosg("eval-qmaps", "no-such-scene", "--out", str(tmp_path / "q.json"))
    assert res.returncode != 0 and "no-such-scene" in res.stderr and "Traceback" not in res.stderr
    scene = resolve_shipped(SCENE)[0]
    before = scene.read_bytes()
    res = iosg("eval-qmaps", str(scene), "--out", str(scene))
    assert res.returncode != 0 and "--out" in res.stderr and scene.read_bytes() == before
    used = tmp_path / "pics"
    used.mkdir()
    (used / "mine.txt").write_text("keep")
    res = iosg("eval-qmaps", SCENE, "--out", str(tmp_path / "q.json"), "--pictures", str(used))
    assert res.returncode != 0 and "--pictures" in res.stderr and (used / "mine.txt").read_text() == "keep"
    assert not (tmp_path / "q.json").exists()


def test_library_takes_loaded_models_with_the_oracle_similarity():
    from iosg_cli.errors import IosgError
    from iosg_cli.policy.coordinator import load_bundle
    from iosg_cli.scene.shipped import resolve_shipped

    dqn, _ = load_bundle("zoo:coordination-default", None)
    files = resolve_shipped(SCENE)
    config = QmapEvalConfig(tries=2, pushes=1, oracle_tries=1, similarity="oracle", coordinator=None)
    seen = []
    report = evaluate_qmaps((dqn, None), files, config, progress=seen.append)
    assert len(seen) == 1 and report["states"] == seen and report["model"] == "<loaded models>"
    st = seen[0]
    assert st["p_c"] is None and [t["source"] for t in st["tries"]] == ["best", "best", "oracle", "push"]
    assert report["overall"]["states"] == 1 and report["settings"]["similarity"] == "oracle"
    with pytest.raises(IosgError, match="workers"):
        evaluate_qmaps(dqn, files, QmapEvalConfig(workers=2, similarity="oracle"))
    with pytest.raises(IosgError, match="--tries"):
        evaluate_qmaps(dqn, files, QmapEvalConfig(tries=0))
