"""iosg calibrate: check a camera-to-robot calibration by eye, fit the table height, write the simulator's."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.markup import escape
from rich.table import Table

from iosg_cli.commands.ui import console

app = typer.Typer(help="Check a calibration (workspace drawn on the camera image), fit the table height, or write "
                       "the simulator's calibration as an example.", no_args_is_help=True)


def _frame(camera: str, camera_opt: list[str], calibration: Optional[Path]):
    from iosg_cli.real.check import capture_for_check
    from iosg_cli.real.drivers import DriverContext, parse_options
    from iosg_cli.real.setup import open_camera, resolve_calibration
    from iosg_cli.real.visibility import workspace_in_image

    opts = parse_options(camera_opt, "--camera-opt")
    cal = resolve_calibration(calibration, camera, opts)
    if cal.intrinsics is not None:                  # the corners in the image, before the camera is opened
        workspace_in_image(cal.camera_info(cal.intrinsics), cal)
    cam = open_camera(camera, opts, DriverContext(calibration=cal, say=lambda text: console.print(escape(text))))
    return (cal, *capture_for_check(cam, cal))


@app.command("check")
def check(camera: str = typer.Option(..., "--camera", help="Camera driver (realsense, replay, sim, ...)."),
          camera_opt: List[str] = typer.Option([], "--camera-opt", help="key=value option of the camera driver."),
          calibration: Optional[Path] = typer.Option(None, "--calibration", help="Calibration YAML to check "
                                                      "(default: the simulator's for sim)."),
          out: Path = typer.Option(Path("check.png"), "--out", "-o", help="PNG to write."),
          report: Optional[Path] = typer.Option(None, "--report", help="JSON report (default: --out with .json).")):
    """Draw the workspace grid and corners on a camera frame, beside the heightmaps, and fit the table plane."""
    from iosg_cli.fileio import atomic_write_json, check_output_file, refuse_input_as_output, write_png
    from iosg_cli.real.check import calibration_check

    report = report or out.with_suffix(".json")
    for path, option in ((out, "--out"), (report, "--report")):
        refuse_input_as_output(path, [calibration] if calibration else [], option)
        check_output_file(path, option)
    cal, intrinsics, rgb, depth, repair = _frame(camera, camera_opt, calibration)
    result = calibration_check(rgb, depth, intrinsics, cal, repair.to_dict())
    write_png(out, result.image)
    atomic_write_json(report, {"camera": camera, "calibration": str(calibration or cal.source),
                               "intrinsics": intrinsics.to_dict(), **result.to_dict()})
    table = Table(title=f"calibration check ({escape(str(calibration or cal.source))})")
    table.add_column("item")
    table.add_column("value")
    for name, uv in result.corners.items():
        table.add_row(f"corner {name}", "off the image" if uv is None else f"u {uv[0]:.1f}, v {uv[1]:.1f} px")
    if result.table is not None:
        t = result.table
        table.add_row("table plane height", f"{1000 * t.height:.1f} mm (calibration {1000 * cal.table_height:.1f} mm, "
                                            f"off by {1000 * t.offset:+.1f} mm)")
        table.add_row("table tilt", f"{t.tilt_deg:.2f} deg")
        table.add_row("plane residual", f"{1000 * t.rms:.2f} mm RMS over {100 * t.inliers:.0f} % of the points")
    else:
        table.add_row("table plane", "none found")
    table.add_row("missing depth", f"{100 * repair.invalid:.2f} % ({repair.filled_pixels} px filled)")
    console.print(table)
    console.print(f"wrote {escape(str(out))} and {escape(str(report))}", highlight=False)


@app.command("table")
def table_height(camera: str = typer.Option(..., "--camera", help="Camera driver."),
                 camera_opt: List[str] = typer.Option([], "--camera-opt", help="key=value option of the camera."),
                 calibration: Optional[Path] = typer.Option(None, "--calibration", help="Calibration YAML."),
                 out: Optional[Path] = typer.Option(None, "--out", "-o", help="Write a copy of the calibration with "
                                                    "the fitted table height here (never over the input).")):
    """Fit the table plane in one frame (clear the table first) and give its height in the robot frame."""
    from iosg_cli.fileio import atomic_write_text, check_output_file, refuse_input_as_output
    from iosg_cli.real.calibration import dump_calibration
    from iosg_cli.real.check import fit_table

    if out is not None:
        refuse_input_as_output(out, [calibration] if calibration else [], "--out")
        check_output_file(out, "--out")
    cal, intrinsics, rgb, depth, _ = _frame(camera, camera_opt, calibration)
    fit = fit_table(depth, cal.camera_info(intrinsics), cal)
    console.print(f"table plane: {fit.height:.4f} m at the workspace centre (calibration {cal.table_height:.4f} m), "
                  f"tilt {fit.tilt_deg:.2f} deg, residual {1000 * fit.rms:.2f} mm RMS, {100 * fit.inliers:.0f} % of "
                  "the workspace points on it", highlight=False)
    console.print(f"calibration line: table_height: {fit.height:.4f}", highlight=False)
    if out is not None:
        import yaml

        from iosg_cli.real.calibration import calibration_from_dict

        text = dump_calibration(cal.with_table_height(fit.height))
        calibration_from_dict(yaml.safe_load(text), str(out))       # still valid (limits, poses) before writing
        atomic_write_text(out, text)
        console.print(f"wrote {escape(str(out))}", highlight=False)


@app.command("sim")
def sim(out: Path = typer.Option(..., "--out", "-o", help="YAML file to write.")):
    """Write the simulator camera's calibration: an example to start a real one from, and the sim drivers' own."""
    from iosg_cli.fileio import atomic_write_text, check_output_file
    from iosg_cli.real.calibration import dump_calibration, sim_calibration

    check_output_file(out, "--out")
    if out.exists():
        from iosg_cli.errors import IosgError

        raise IosgError(f"{out} exists", source="--out", fix="give a new file name; iosg does not replace it")
    atomic_write_text(out, "# iosg calibration: the simulator's camera (robot frame = simulator world)\n" +
                      dump_calibration(sim_calibration()))
    console.print(f"wrote {escape(str(out))}", highlight=False)
