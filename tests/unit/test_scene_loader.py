import textwrap

import pytest

from iosg_cli.errors import SceneError
from iosg_cli.scene.loader import dump_scene, find_scene_files, load_scene
from iosg_cli.scene.shipped import shipped_scene_files

GOOD = """
name: small
task: coordination
objects:
  - name: target
    shape: cube
    color: red
    position: [0.5, 0.0, 0.02]
    target: true
  - name: wall
    shape: cuboid
    color: [184, 179, 168]
    position: [0.5, 0.05, 0.015]
    orientation: [0, 0, 1.57]
    texture: {kind: stripes, colors: [red, white]}
"""


def write(tmp_path, text, name="scene.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_good_scene_loads_and_round_trips(tmp_path):
    scene = load_scene(write(tmp_path, GOOD))
    assert scene.target().name == "target"
    assert scene.objects[0].color == (1.0, 0.0, 0.0)
    assert scene.objects[1].texture.kind == "stripes"
    assert scene.motion_limit() == 5
    again = load_scene(write(tmp_path, dump_scene(scene), "again.yaml"))
    assert [o.position for o in again.objects] == [o.position for o in scene.objects]
    assert again.objects[1].color == pytest.approx(scene.objects[1].color)


def test_all_shipped_scenes_are_valid():
    files = shipped_scene_files()
    assert len([f for f in files if "coordination" in str(f)]) == 8
    assert len([f for f in files if "exploration" in str(f)]) == 4
    assert len([f for f in files if "confusing" in str(f)]) == 6
    for f in files + shipped_scene_files("training"):
        load_scene(f)


@pytest.mark.parametrize("bad, field, fix", [
    (GOOD.replace("    target: true", "    target: true\n    colour: red"), "objects[0].colour", "color"),
    (GOOD.replace("shape: cube", "mesh: missing.obj"), "objects[0].mesh", "existing mesh"),
    (GOOD.replace("color: red", "color: reddish"), "objects[0].color", "colour name"),
    (GOOD.replace("[0.5, 0.0, 0.02]", "[0.9, 0.0, 0.02]"), "objects[0].position", "inside the workspace"),
    (GOOD.replace("    texture:", "    target: true\n    texture:"), "objects[1].target", "exactly one"),
    (GOOD.replace("task: coordination", "task: coordinate"), "task", "coordination"),
    (GOOD.replace("shape: cube", "shape: sphere"), "objects[0].shape", "cube"),
    (GOOD.replace("[0.5, 0.0, 0.02]", "[0.5, 0.0]"), "objects[0].position", "[0.0, 0.0, 0.0]"),
])
def test_malformed_scenes_name_file_field_and_fix(tmp_path, bad, field, fix):
    path = write(tmp_path, bad)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    err = info.value
    assert err.source == str(path)
    assert err.field == field
    assert fix in (err.fix or "") or fix in err.message
    assert str(path) in str(err) and "fix:" in str(err)


def test_yaml_syntax_error_names_the_line(tmp_path):
    path = write(tmp_path, "name: x\nobjects: [\n")
    with pytest.raises(SceneError, match="not valid YAML") as info:
        load_scene(path)
    assert info.value.field.startswith("line")


def test_missing_file_and_empty_glob(tmp_path):
    with pytest.raises(SceneError, match="not found"):
        load_scene(tmp_path / "nope.yaml")
    with pytest.raises(SceneError, match="no scene file matches"):
        find_scene_files([str(tmp_path / "*.yaml")])


def test_generator_scene(tmp_path):
    scene = load_scene(write(tmp_path, "name: g\ntask: search-and-grasp\ngenerator: {n_obstacles: 3, n_targets: 1}\n"))
    assert scene.generator.n_obstacles == 3 and scene.motion_limit() == 15
    with pytest.raises(SceneError, match="unknown shape"):
        load_scene(write(tmp_path, "name: g\ngenerator: {shapes: [blob]}\n", "g2.yaml"))
