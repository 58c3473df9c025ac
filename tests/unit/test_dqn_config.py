"""The train-dqn config: the shipped default loads, scene paths follow the config file, bad values are named."""

import shutil

import pytest

from iosg_cli.errors import IosgError
from iosg_cli.scene.shipped import shipped_root
from iosg_cli.train.dqn_config import load_config, warm_started, with_oracle_warm_start


def test_the_shipped_default_has_the_papers_stages():
    cfg = load_config()
    assert [s.kind for s in cfg.stages] == ["greedy", "greedy", "grasp-only", "coordinator"]
    assert cfg.gamma == 0.5 and cfg.lr == 5e-4 and cfg.total_iterations == sum(s.iterations for s in cfg.stages)
    warm = with_oracle_warm_start(cfg, 50)
    assert warm.stages[0].kind == "oracle" and warm.total_iterations == cfg.total_iterations + 50
    assert warm.stages[0].updates == 2 and [s.updates for s in warm.stages[1:]] == [s.updates for s in cfg.stages]
    # DAgger after the demonstrations: the oracle's candidates tried on the learner's states; the run is warm-started
    assert all(s.oracle_tries == 4 for s in warm.stages[1:]) and all(s.oracle_tries == 0 for s in cfg.stages)
    assert warm_started(warm) and not warm_started(cfg)


def test_scene_files_are_found_beside_the_config_wherever_it_runs(tmp_path, monkeypatch):
    (tmp_path / "scenes").mkdir()
    shutil.copy(shipped_root() / "training" / "stage1-3-obstacles.yaml", tmp_path / "scenes" / "mine.yaml")
    (tmp_path / "c.yaml").write_text("stages:\n  - {name: a, scene: scenes/mine.yaml}\n")
    monkeypatch.chdir(tmp_path.parent)
    assert load_config(tmp_path / "c.yaml").stages[0].scene == str((tmp_path / "scenes" / "mine.yaml").resolve())


@pytest.mark.parametrize("text, field", [
    ("gamma: 1.5\nstages:\n  - {name: a}\n", "gamma"),
    ("stages:\n  - {name: a, epsilon_start: 2}\n", "stages[0].epsilon_start"),
    ("stages:\n  - {name: a, iterations: 0}\n", "stages[0].iterations"),
    ("stages:\n  - {name: a, updates: 0}\n", "stages[0].updates"),
    ("stages: []\n", "stages"),
    ("coordinator: {tau: 3}\nstages:\n  - {name: a}\n", "coordinator.tau"),
    ("dqn: {trunk: vgg}\nstages:\n  - {name: a}\n", "dqn"),
    ("stages:\n  - {name: a, scene: missing.yaml}\n", "stages[0].scene"),
    ("stages: [\n", None),
    ("labels: {batch_size: 0}\nstages:\n  - {name: a}\n", "labels.batch_size"),
    ("labels: {pushes: -1}\nstages:\n  - {name: a}\n", "labels.pushes"),
    ("labels: {weight: -1}\nstages:\n  - {name: a}\n", "labels.weight"),
    ("labels: {tries: 3}\nstages:\n  - {name: a}\n", "labels.tries"),
    ("change_pixels: -5\nstages:\n  - {name: a}\n", "change_pixels"),
    ("validation: {trials: 0}\nstages:\n  - {name: a}\n", "validation.trials"),
    ("validation: {scenes: [nowhere]}\nstages:\n  - {name: a}\n", "validation.scenes[0]"),
    ("validation: {scenes: 3}\nstages:\n  - {name: a}\n", "validation.scenes"),
    ("tensorboard: maybe\nstages:\n  - {name: a}\n", "tensorboard"),
    ("stages:\n  - {name: a, oracle_tries: -1}\n", "stages[0].oracle_tries"),
    ("stages:\n  - {name: a, scene: [stage1-3-obstacles, nowhere]}\n", "stages[0].scene"),
    ("stages:\n  - {name: a, scene: []}\n", "stages[0].scene"),
])
def test_bad_configs_name_the_field(tmp_path, text, field):
    (tmp_path / "c.yaml").write_text(text)
    with pytest.raises(IosgError) as info:
        load_config(tmp_path / "c.yaml")
    message = str(info.value)
    assert "c.yaml" in message and (field is None or field in message), message


def test_a_stage_mixes_its_scenes_episode_by_episode(tmp_path):
    from iosg_cli.train.dqn_config import episode_scene

    (tmp_path / "c.yaml").write_text("stages:\n  - {name: a, scene: [stage1-3-obstacles, coordination-packed]}\n")
    stage = load_config(tmp_path / "c.yaml").stages[0]
    assert [episode_scene(stage, e).stem for e in range(3)] == ["stage1-3-obstacles", "coordination-packed",
                                                                  "stage1-3-obstacles"]
