"""Calibration files: a valid one round-trips; each kind of mistake names the file, the field and the fix."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from iosg_cli.real.calibration import (CalibrationError, dump_calibration, load_calibration, quaternion_matrix,
                                       sim_calibration)


def _write(tmp_path, data, name="cal.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def _valid():
    return {"camera": {"intrinsics": {"width": 640, "height": 480, "fx": 610.0, "fy": 611.0, "cx": 320.5, "cy": 239.5}},
            "camera_to_robot": {"translation": [0.5, 0.0, 0.8], "quaternion": [1.0, 0.0, 0.0, 0.0]},
            "workspace": {"x": [0.3, 0.748], "y": [-0.224, 0.224]}, "table_height": 0.02,
            "tool": {"offset": [0.0, 0.0, 0.1034], "yaw_offset": 0.785}}


def test_valid_file_loads_and_round_trips(tmp_path):
    cal = load_calibration(_write(tmp_path, _valid()))
    assert cal.intrinsics.width == 640 and cal.intrinsics.cx == 320.5
    assert cal.workspace.shape == (224, 224) and cal.workspace.z == pytest.approx((0.02, 0.42))
    assert cal.table_height == 0.02 and cal.tool.offset[2] == 0.1034
    # quaternion (1, 0, 0, 0): 180 degrees about x, the camera looking down
    np.testing.assert_allclose(cal.camera_to_robot[:3, 2], [0, 0, -1], atol=1e-12)
    again = load_calibration(_write(tmp_path, dump_calibration(cal), "again.yaml"))
    np.testing.assert_array_equal(again.camera_to_robot, cal.camera_to_robot)
    assert again.workspace == cal.workspace and again.intrinsics == cal.intrinsics and again.tool == cal.tool


def test_sim_calibration_matches_the_simulator_camera():
    from iosg_cli.sim.camera import CameraSpec

    cal = sim_calibration()
    np.testing.assert_allclose(cal.camera_to_robot, CameraSpec().info().pose)
    assert cal.intrinsics is None and cal.table_height == 0.0


@pytest.mark.parametrize("change, field, words", [
    (lambda d: d.pop("camera_to_robot"), "camera_to_robot", "missing field"),
    (lambda d: d["camera_to_robot"].update(quaternion=[0.5, 0.0, 0.0, 0.0]), "camera_to_robot.quaternion", "norm"),
    (lambda d: d.update(camera_to_robot={"matrix": [[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}),
     "camera_to_robot.matrix", "not a rotation"),
    (lambda d: d.update(camera_to_robot={"matrix": [[1, 0, 0], [0, 1, 0]]}), "camera_to_robot.matrix", "rows of 4"),
    (lambda d: d["workspace"].update(x=[0.3, 0.7491]), "workspace.x", "whole number"),
    (lambda d: d["workspace"].update(y=[0.2, -0.2]), "workspace.y", "low < high"),
    (lambda d: d["camera"]["intrinsics"].update(cx=700.0), "camera.intrinsics.cx", "outside the image"),
    (lambda d: d["camera"]["intrinsics"].pop("fy"), "camera.intrinsics.fy", "missing field"),
    (lambda d: d["camera"].update(intrinsics="from-devise"), "camera.intrinsics", "unknown value"),
    (lambda d: d.update(tabel_height=0.0), "tabel_height", "did you mean 'table_height'"),
    (lambda d: d.update(table_height="high"), "table_height", "must be a number"),
    (lambda d: d.update(limits={"x": [0.4, 0.6]}), "limits", "not inside the limits"),
    (lambda d: d.update(limits={"z": [0.0, 0.1]}), "limits.z", "approach height"),
    (lambda d: d["tool"].update(offset=[0.0, float("nan"), 0.0]), "tool.offset", "entry 2 of 3 is nan"),
])
def test_mistakes_name_file_field_and_fix(tmp_path, change, field, words):
    data = _valid()
    change(data)
    path = _write(tmp_path, data)
    with pytest.raises(CalibrationError) as err:
        load_calibration(path)
    text = str(err.value)
    assert err.value.source == str(path) and err.value.field == field and words in text and "fix:" in text


def test_unreadable_files(tmp_path):
    with pytest.raises(CalibrationError, match="not found"):
        load_calibration(tmp_path / "missing.yaml")
    with pytest.raises(CalibrationError, match="not valid YAML") as err:
        load_calibration(_write(tmp_path, "camera_to_robot: [1, 2\n"))
    assert "line" in err.value.field
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CalibrationError, match="not a text file"):
        load_calibration(binary)


def test_quaternion_matrix_is_a_rotation_about_its_axis():
    angle = 0.7
    q = [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]
    np.testing.assert_allclose(quaternion_matrix(q), [[math.cos(angle), -math.sin(angle), 0],
                                                      [math.sin(angle), math.cos(angle), 0], [0, 0, 1]], atol=1e-12)


def test_poses_must_lie_inside_the_limits(tmp_path):
    data = _valid()
    data["poses"] = {"home": [0.3, 0.3, 0.3], "drop": [0.5, 0.9, 0.1]}
    with pytest.raises(CalibrationError) as err:
        load_calibration(_write(tmp_path, data))
    assert err.value.field == "poses.drop" and "outside the limits" in str(err.value)
    data["poses"]["drop"] = [0.5, 0.3, 0.1]
    cal = load_calibration(_write(tmp_path, data, "ok.yaml"))
    assert cal.poses.home == (0.3, 0.3, 0.3) and cal.poses.drop == (0.5, 0.3, 0.1)
    assert load_calibration(_write(tmp_path, dump_calibration(cal), "again.yaml")).poses == cal.poses


def _readme_calibration() -> str:
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = text[text.index("### Calibration\n"):]
    start = section.index("```yaml\n") + len("```yaml\n")
    return section[start:section.index("```", start)]


def test_the_readme_example_is_a_valid_calibration(tmp_path):
    cal = load_calibration(_write(tmp_path, _readme_calibration()))
    assert cal.poses.home is not None and cal.poses.drop is not None and cal.workspace.shape == (224, 224)


@pytest.mark.parametrize("change, field, words, example", [
    (lambda d: d["tool"].update(offset=[0.0, float("nan"), 0.0]), "tool.offset",
     "entry 2 of 3 is nan, not a finite number", "[0.0, 0.0, 0.0] (metres)"),
    (lambda d: d.update(poses={"home": [0.3, float("inf"), 0.3]}), "poses.home",
     "entry 2 of 3 is inf, not a finite number", "[0.30, 0.35, 0.30] (metres)"),
    (lambda d: d["camera_to_robot"].update(translation=[0.5, "0.0", 0.8]), "camera_to_robot.translation",
     "entry 2 of 3 is '0.0', not a number", "[0.5, 0.0, 0.75] (metres)"),
    (lambda d: d["workspace"].update(x=[float("-inf"), 0.748]), "workspace.x",
     "entry 1 of 2 is -inf, not a finite number", "[0.276, 0.724] (metres)"),
    (lambda d: d.update(camera={"depth_range": [0.05, float("nan")]}), "camera.depth_range",
     "entry 2 of 2 is nan, not a finite number", "[0.05, 2.0] (metres)"),
    (lambda d: d.update(poses={"drop": [0.5, 0.3]}), "poses.drop", "must be a list of 3 numbers, got [0.5, 0.3]",
     "[0.50, 0.30, 0.10] (metres)"),
])
def test_a_list_entry_that_is_not_a_finite_number_is_named(tmp_path, change, field, words, example):
    data = _valid()
    change(data)
    path = _write(tmp_path, data)
    with pytest.raises(CalibrationError) as err:
        load_calibration(path)
    assert err.value.source == str(path) and err.value.field == field and words in err.value.message
    assert example in err.value.fix and "[0.0, 0.0, 0.0]" not in err.value.fix.replace(example, "")


def _visible_x(d_px: float) -> float:
    """The table x that the sim camera sees ``d_px`` pixels beyond its image's top edge."""
    from iosg_cli.sim.camera import CameraSpec

    info = CameraSpec().info()
    return 0.5 + (info.cy + 0.5 + d_px) * 0.75 / info.fy


def test_every_workspace_corner_must_project_into_the_image(tmp_path):
    from dataclasses import replace

    from iosg_cli.real.visibility import workspace_in_image
    from iosg_cli.sim.camera import CameraSpec
    from iosg_cli.types import Workspace

    info, cal = CameraSpec().info(), sim_calibration()
    assert set(workspace_in_image(info, cal)) == {"x_min,y_min", "x_max,y_min", "x_max,y_max", "x_min,y_max"}
    readme = yaml.safe_load(_readme_calibration())
    readme["camera"]["intrinsics"] = {"width": 640, "height": 480, "fx": 615.2, "fy": 615.4, "cx": 322.1, "cy": 241.7}
    for data in (_valid(), readme):                                      # the other tests' files pass too
        given = load_calibration(_write(tmp_path, data))
        workspace_in_image(given.camera_info(given.intrinsics), given)
    inside = replace(cal, workspace=Workspace(x=(_visible_x(1.5) - 0.448, _visible_x(1.5))))
    workspace_in_image(info, inside)                                     # within the 2 px margin
    outside = replace(cal, workspace=Workspace(x=(_visible_x(2.5) - 0.448, _visible_x(2.5))))
    with pytest.raises(CalibrationError) as err:
        workspace_in_image(info, outside)
    assert err.value.source == "<sim>" and err.value.field == "workspace"
    assert "the workspace corner x_max,y_min" in err.value.message and "2.5 px above the top edge" in err.value.message
    assert "shrink workspace x and y" in err.value.fix and "metres, not millimetres" in err.value.fix
    looking_up = np.eye(4)
    looking_up[:3, 3] = (0.5, 0.0, 0.75)
    with pytest.raises(CalibrationError, match="x_min,y_min .* lies behind the camera"):
        workspace_in_image(replace(info, pose=looking_up), replace(cal, camera_to_robot=looking_up))
