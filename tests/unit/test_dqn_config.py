"""The train-dqn config: the shipped default loads, scene paths follow the config file, bad values are named."""

import shutil

import pytest

from iosg_cli.errors import IosgError
from iosg_cli.scene.shipped import shipped_root
from iosg_cli.train.dqn_config import load_config, with_oracle_warm_start


def test_the_shipped_default_has_the_papers_stages():
    cfg = load_config()
    assert [s.kind for s in cfg.stages] == ["greedy", "greedy", "grasp-only", "coordinator"]
    assert cfg.gamma == 0.5 and cfg.lr == 5e-4 and cfg.total_iterations == sum(s.iterations for s in cfg.stages)
    warm = with_oracle_warm_start(cfg, 50)
    assert warm.stages[0].kind == "oracle" and warm.total_iterations == cfg.total_iterations + 50
    assert warm.stages[0].updates == 4 and all(s.updates == 1 for s in warm.stages[1:])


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
])
def test_bad_configs_name_the_field(tmp_path, text, field):
    (tmp_path / "c.yaml").write_text(text)
    with pytest.raises(IosgError) as info:
        load_config(tmp_path / "c.yaml")
    message = str(info.value)
    assert "c.yaml" in message and (field is None or field in message), message
