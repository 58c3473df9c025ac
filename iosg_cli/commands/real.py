"""iosg run-real: the search-and-grasp task on a real arm and RGB-D camera (or their sim / replay stand-ins)."""

from __future__ import annotations

import signal
from pathlib import Path
from typing import List, Optional

import typer
from rich.markup import escape
from rich.table import Table

from iosg_cli.commands.ui import console, err_console, fmt_num


def step_table() -> Table:
    table = Table(title="run-real: motions")
    for col, justify in (("#", "right"), ("action", "left"), ("robot command", "left"), ("reply", "left"),
                         ("target held", "left"), ("perceive ms", "right"), ("decide ms", "right"),
                         ("execute s", "right")):
        table.add_column(col, justify=justify)
    return table


def add_step_row(table: Table, record: dict) -> None:
    a, c, r, t = record["action"], record["command"] or {}, record["reply"] or {}, record["timings"]
    pos = c.get("position") or [float("nan")] * 3
    table.add_row(str(record["index"]), f"{a['primitive']} r{a['r']} ({a['i']}, {a['j']})",
                  f"({pos[0]:.3f}, {pos[1]:.3f}, {pos[2]:.3f}) yaw {c.get('yaw', float('nan')):.2f}",
                  escape("held" if r.get("held") else "nothing held"),
                  escape(f"{'yes' if record['held_target'] else 'no'} ({record['held_target_from']})"),
                  fmt_num(1000 * t["perceive_s"], 0), fmt_num(1000 * t["decide_s"], 0), fmt_num(t["execute_s"], 2))


def _ask(question: str) -> str:
    from rich.prompt import Prompt

    return Prompt.ask(escape(question), console=console)


def run_real_command(
    reference: Optional[Path] = typer.Option(None, "--reference", help="Picture of the target: PNG/JPEG (its alpha "
                                              "channel or --reference-mask marks the target) or a record's "
                                              "reference.npz. Optional with the sim camera (the scene's reference)."),
    reference_mask: Optional[Path] = typer.Option(None, "--reference-mask", help="Grey PNG, non-zero on the target."),
    camera: str = typer.Option(..., "--camera", help="Camera driver: realsense, replay, sim or a plugin's."),
    camera_opt: List[str] = typer.Option([], "--camera-opt", help="key=value option of the camera driver "
                                         "(e.g. scene=coordination-01 for sim, path=RECORD for replay)."),
    robot: str = typer.Option(..., "--robot", help="Robot driver: franka, ur, tcp-json, dry-run, sim or a plugin's."),
    robot_opt: List[str] = typer.Option([], "--robot-opt", help="key=value option of the robot driver "
                                        "(e.g. host=172.16.0.2, port=5555, answers=t,n)."),
    calibration: Optional[Path] = typer.Option(None, "--calibration", help="Calibration YAML (README, 'Running on a "
                                                "real arm'). Default: the simulator's for sim, the record's for "
                                                "replay."),
    policy: str = typer.Option("iosg-coordinator", "--policy", "-p", help="A policy iosg eval runs (not a "
                                                                           "privileged one)."),
    model: Optional[str] = typer.Option(None, "--model", help="The learned policy's models: run folder, checkpoint "
                                                           "folder or zoo:NAME (default: the shipped bundle)."),
    tau: Optional[float] = typer.Option(None, "--tau", help="Grasp threshold of a coordinator policy."),
    similarity: Optional[str] = typer.Option(None, "--similarity", help="Similarity backend (default: tsn for "
                                                                         "learned policies)."),
    similarity_model: Optional[str] = typer.Option(None, "--similarity-model", help="Checkpoint for --similarity tsn."),
    segmenter: str = typer.Option("depth", "--segmenter", help="Segmenter."),
    max_motions: int = typer.Option(15, "--max-motions", min=1, help="Stop after this many motions."),
    seed: int = typer.Option(0, "--seed", help="Seed of the policy's randomness."),
    record: Optional[Path] = typer.Option(None, "--record", help="New folder for the record (frames, maps, "
                                                              "actions, replies, timings): replayable."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="JSON report of the run."),
    confirm: bool = typer.Option(False, "--confirm", help="Ask before every motion."),
    device: str = typer.Option("cpu", "--device", help="cpu, or cuda for learned policies."),
    avoid_failed: bool = typer.Option(True, "--avoid-failed/--repeat-failed", help="Coordinator policies: skip a "
                                      "motion that just failed on an unchanged scene."),
):
    """Search for the target and grasp it with a real arm and RGB-D camera, through the same loop as iosg eval."""
    from iosg_cli.errors import IosgError
    from iosg_cli.fileio import check_output_file, refuse_input_as_output
    from iosg_cli.policy.coordinator import check_tau
    from iosg_cli.real.drivers import DriverContext, OperatorStop, parse_options
    from iosg_cli.real.record import check_record_folder
    from iosg_cli.real.run import RunConfig, SignalInterrupt, load_reference, stop_signals_interrupt
    from iosg_cli.real.setup import check_real_perception, policy_options, resolve_calibration

    cam_opts, rob_opts = parse_options(camera_opt, "--camera-opt"), parse_options(robot_opt, "--robot-opt")
    check_tau(tau, "--tau")
    options = policy_options(policy, model, tau, device, avoid_failed)
    similarity = similarity or "tsn"            # S decides whether a held object is the target, for every policy
    check_real_perception(segmenter, similarity)
    cal = resolve_calibration(calibration, camera, cam_opts)
    inputs = [p for p in (reference, reference_mask, calibration) if p is not None]
    for key, value in (*cam_opts.items(), *rob_opts.items()):       # a replayed record is an input too
        folder = Path(str(value))
        if key in ("path", "answers") and folder.exists():
            inputs += [folder, *(p for p in folder.rglob("*") if p.is_file())] if folder.is_dir() else [folder]
    if record is not None:
        check_record_folder(record)
        refuse_input_as_output(record, inputs, "--record")
        check_output_file(record / "run.json", "--record")
    if out is not None:
        refuse_input_as_output(out, inputs, "--out")
        check_output_file(out, "--out")
    view = load_reference(reference, reference_mask) if reference is not None else None
    if view is None and camera != "sim":
        raise IosgError("no reference image of the target", source="--reference",
                        fix="give --reference IMAGE (a photo of the target; only the sim camera has its own)")
    context = DriverContext(calibration=cal, say=lambda text: console.print(escape(text), highlight=False),
                            ask=_ask if console.is_terminal else None)
    settings = {"policy": policy, "policy_options": options, "camera": camera, "camera_options": cam_opts,
                "robot": robot, "robot_options": rob_opts, "similarity": similarity, "segmenter": segmenter,
                "similarity_model": similarity_model, "max_motions": max_motions, "seed": seed,
                "calibration": str(calibration or cal.source), "reference": str(reference or "<sim scene>")}
    config = RunConfig(policy, options, similarity, segmenter, similarity_model, max_motions, seed)
    opened: dict = {}                               # what set-up got to: "robot", "recorder"
    with stop_signals_interrupt():                  # SIGTERM and SIGHUP stop the robot as Ctrl-C does
        try:
            cam, rob, view, recorder = _open_drivers(camera, cam_opts, robot, rob_opts, context, view, record,
                                                     settings, opened)
            result = _drive(cam, rob, cal, view, config, recorder, confirm)
            _report(result, out, record, {"camera": camera, "robot": robot, "policy": policy})
        except KeyboardInterrupt as exc:
            name = signal.Signals(exc.signum).name if isinstance(exc, SignalInterrupt) else "Ctrl-C"
            done = ("the robot was told to stop" if "robot" in opened else
                    f"before the robot {escape(robot)} was connected: nothing moved")
            kept = (f"; the record under {escape(str(record))} holds the motions so far" if "recorder" in opened
                    else "; no record was written" if record else "")
            err_console.print(f"[red]interrupted[/] by {name}: {done}{kept}", highlight=False)
            raise typer.Exit(128 + exc.signum if isinstance(exc, SignalInterrupt) else 130)
        except OperatorStop as exc:
            err_console.print(f"[yellow]stopped[/]: {escape(str(exc))}", highlight=False)
            raise typer.Exit(1)


def _report(result, out: Path | None, record: Path | None, names: dict) -> None:
    """Say how the run ended; write the --out report."""
    from iosg_cli.fileio import atomic_write_json

    verdict = "[green]target grasped[/]" if result.success else f"[yellow]not grasped[/] ({escape(result.reason)})"
    console.print(f"{verdict} after {result.motions} motion(s) in {result.seconds:.1f} s", highlight=False)
    if out is not None:
        atomic_write_json(out, {**names, **result.to_dict()})
        console.print(f"wrote {escape(str(out))}", highlight=False)
    if record is not None:
        console.print(f"record: {escape(str(record))}", highlight=False)


def _open_drivers(camera: str, cam_opts: dict, robot: str, rob_opts: dict, context, view, record, settings: dict,
                  opened: dict):
    """(camera, robot, reference view, recorder or None); whatever was opened is stopped and closed on failure.
    ``opened`` gets "robot" once the robot is connected and "recorder" once the record is started."""
    from iosg_cli.real.record import RunRecorder
    from iosg_cli.real.setup import close_drivers, open_camera, open_robot

    cam = rob = None
    try:
        cam = open_camera(camera, cam_opts, context)
        rob = opened["robot"] = open_robot(robot, rob_opts, context)
        if view is None:
            view = cam.reference_view()
        recorder = None
        if record is not None:
            recorder = opened["recorder"] = RunRecorder(record, settings)
    except BaseException:
        close_drivers(cam, rob)
        raise
    return cam, rob, view, recorder


def _drive(cam, rob, cal, view, config, recorder, confirm: bool):
    """``run_real`` with the motions shown as they go: a live table in a terminal, else one line per motion."""
    from iosg_cli.real.run import run_real

    def ask_first(command) -> bool:
        from rich.prompt import Confirm

        x, y, z = command.position
        return Confirm.ask(f"send {command.kind} {command.index} at x {x:.3f} y {y:.3f} z {z:.3f}, yaw "
                           f"{command.yaw:.2f}?", console=console, default=False)

    table = step_table()
    live = console.is_terminal and not confirm and rob.name != "dry-run"    # prompts and prints need a plain console
    if live:
        from rich.live import Live

        with Live(table, console=console, refresh_per_second=4):
            return run_real(cam, rob, cal, view, config, recorder=recorder, on_step=lambda r: add_step_row(table, r))
    result = run_real(cam, rob, cal, view, config, recorder=recorder, confirm=ask_first if confirm else None,
                      on_step=lambda r: (add_step_row(table, r), console.print(_row_line(r), highlight=False)))
    console.print(table)
    return result


def _row_line(record: dict) -> str:
    a, t = record["action"], record["timings"]
    held = "target held" if record["held_target"] else ("held" if (record["reply"] or {}).get("held") else "-")
    return (f"motion {record['index']}: {a['primitive']} r{a['r']} ({a['i']}, {a['j']}) -> {held}; perceive "
            f"{1000 * t['perceive_s']:.0f} ms, decide {1000 * t['decide_s']:.0f} ms, execute {t['execute_s']:.2f} s")
