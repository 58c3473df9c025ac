"""iosg eval refuses a grasp threshold outside [0, 1] and a bundle whose parts are not what the policy needs."""

import json
import os
import shutil
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.cli import iosg  # noqa: E402

from iosg_cli.errors import IosgError  # noqa: E402
from iosg_cli.evaluation.runner import EvalConfig, run_evaluation  # noqa: E402
from iosg_cli.policy.coordinator import check_tau, load_bundle, resolve_bundle  # noqa: E402
from iosg_cli.scene.shipped import shipped_root  # noqa: E402
from iosg_cli.zoo.resolve import resolve_model  # noqa: E402

ZOO_BUNDLE = resolve_model("zoo:coordination-default")
SCENE = shipped_root() / "coordination" / "coordination-01.yaml"


def bundle_copy(tmp_path, swap: dict | None = None):
    """The shipped bundle copied to tmp_path/B, with part folders replaced by others ({part: source part})."""
    folder = tmp_path / "B"
    shutil.copytree(ZOO_BUNDLE, folder)
    for part, source in (swap or {}).items():
        shutil.rmtree(folder / part)
        shutil.copytree(ZOO_BUNDLE / source, folder / part)
    return folder


@pytest.mark.parametrize("tau", ["nan", "5", "-1", "inf"])
def test_a_tau_outside_0_1_is_refused_before_any_trial(tmp_path, tau):
    out = tmp_path / "r.json"
    res = iosg("eval", "coordination-01", "--policy", "iosg-coordinator", "--tau", tau, "--trials", "1",
               "--out", str(out))
    assert res.returncode == 2, res.stdout + res.stderr
    assert "--tau" in res.stderr and "from 0 to 1" in res.stderr and "fix:" in res.stderr and "[0, 1]" in res.stderr
    assert "Traceback" not in res.stderr and "overall" not in res.stdout
    assert not out.exists()


def test_the_library_refuses_a_tau_outside_0_1_too(tmp_path):
    assert check_tau(None) is None and check_tau(0) == 0.0 and check_tau(1) == 1.0 and check_tau(0.8) == 0.8
    for bad in (float("nan"), float("inf"), -0.1, 1.5, True, "0.5"):
        with pytest.raises(IosgError, match="from 0 to 1") as err:
            check_tau(bad)
        assert err.value.source == "tau"
    from iosg_cli.policy import make_policy

    with pytest.raises(IosgError, match=r"tau: the grasp threshold must be a number from 0 to 1, got nan"):
        make_policy("iosg-coordinator", tau=float("nan"))
    config = EvalConfig(policy="iosg-coordinator", trials=1, policy_options=(("tau", 5.0),))
    with pytest.raises(IosgError, match="policy_options tau: the grasp threshold .* got 5.0"):
        run_evaluation([SCENE], config)
    policy = make_policy("gti-coordinator", tau=1)
    assert policy.tau == 1.0


def test_a_gti_coordinator_in_coordinator_is_refused_with_its_path_and_variants(tmp_path):
    bundle = bundle_copy(tmp_path, {"coordinator": "gti-coordinator"})
    out = tmp_path / "r.json"
    res = iosg("eval", "coordination-01", "--policy", "iosg-coordinator", "--model", str(bundle), "--trials", "1",
               "--out", str(out))
    assert res.returncode == 2, res.stdout + res.stderr
    assert f"{bundle / 'coordinator' / 'config.json'}: variant: coordinator/ holds a 'iosg-coordinator' " \
           "checkpoint of variant 'gti', expected a 'iosg-coordinator' checkpoint of variant 'iosg'" in res.stderr
    assert "fix: put the iosg coordinator in coordinator/" in res.stderr
    assert "Traceback" not in res.stderr and "overall" not in res.stdout and not out.exists()


@pytest.mark.parametrize("swap, part, field, found", [
    ({"gti-coordinator": "coordinator"}, "gti-coordinator", "variant", "of variant 'iosg'"),
    ({"dqn": "coordinator"}, "dqn", "type", "a 'iosg-coordinator' checkpoint of variant 'iosg'"),
    ({"coordinator": "dqn"}, "coordinator", "type", "a 'iosg-dqn' checkpoint,"),
])
def test_every_part_of_a_bundle_is_checked(tmp_path, swap, part, field, found):
    bundle = bundle_copy(tmp_path, swap)
    for coordinator in ("coordinator", "gti-coordinator", None):       # whichever part the caller needs
        with pytest.raises(IosgError) as err:
            load_bundle(bundle, coordinator)
        assert err.value.source == str(bundle / part / "config.json") and err.value.field == field
        assert f"{part}/ holds " in err.value.message and found in err.value.message
    with pytest.raises(IosgError, match=f"{part}/ holds"):
        resolve_bundle(bundle)


def test_a_train_dqn_run_is_checked_at_its_last_checkpoint(tmp_path):
    run = tmp_path / "run"
    shutil.copytree(ZOO_BUNDLE, run / "checkpoints" / "00000012")
    (run / "checkpoints" / "last").write_text("00000012\n")
    assert resolve_bundle(run) == run / "checkpoints" / "00000012"
    config = run / "checkpoints" / "00000012" / "gti-coordinator" / "config.json"
    config.write_text(json.dumps({**json.loads(config.read_text()), "variant": "iosg"}))
    with pytest.raises(IosgError, match="gti-coordinator/ holds .* of variant 'iosg', expected .* of variant 'gti'"):
        load_bundle(run, "gti-coordinator")


def test_run_real_refuses_a_tau_outside_0_1_before_any_driver_opens():
    res = iosg("run-real", "--camera", "sim", "--robot", "dry-run", "--tau", "nan")
    assert res.returncode == 2 and "--tau: the grasp threshold must be a number from 0 to 1, got nan" in res.stderr
    assert "fix:" in res.stderr and "Traceback" not in res.stderr


def test_eval_roc_names_a_checkpoint_taken_before_the_coordinators_learn(tmp_path):
    run = tmp_path / "run"                                 # a train-dqn run stopped in stage 1: dqn/ only
    early = run / "checkpoints" / "00000006"
    shutil.copytree(ZOO_BUNDLE / "dqn", early / "dqn")
    (run / "checkpoints" / "last").write_text("00000006\n")
    png = tmp_path / "roc.png"
    for model, variant in ((run, []), (early, ["--variant", "gti"])):
        res = iosg("eval-roc", "--data", str(run), "--model", str(model), *variant, "--out", str(png),
                   "--min-grasps", "2")
        assert res.returncode == 2, res.stdout + res.stderr
        part = "gti-coordinator" if variant else "coordinator"
        assert f"{early}: the bundle holds dqn/ but no coordinator yet (no {part}/)" in res.stderr
        assert "config.json not found" not in res.stderr and "Traceback" not in res.stderr
        assert "a later checkpoint of the run" in res.stderr and "iosg train-classifiers" in res.stderr
    assert not png.exists()


def test_a_part_whose_config_is_not_an_object_or_has_no_type_is_named(tmp_path):
    bundle = bundle_copy(tmp_path)
    config = bundle / "coordinator" / "config.json"
    for text, found in (("[1, 2]", "a config.json that is not an object (list)"),
                        ('{"variant": "iosg"}', "a config.json with no type of variant 'iosg'")):
        config.write_text(text)
        with pytest.raises(IosgError) as err:
            resolve_bundle(bundle)
        assert err.value.source == str(config) and err.value.field == "type"
        assert f"coordinator/ holds {found}, expected a 'iosg-coordinator' checkpoint" in err.value.message
        assert "None" not in err.value.message
