"""Setting up a run from names and options: the calibration, the camera and robot drivers, the policy options."""

from __future__ import annotations

from pathlib import Path

from iosg_cli.errors import IosgError
from iosg_cli.real.calibration import Calibration, load_calibration, sim_calibration
from iosg_cli.real.drivers import DriverContext
from iosg_cli.real.registry import CAMERAS, ROBOTS, create_driver


def resolve_calibration(calibration: str | Path | None, camera: str, camera_options: dict) -> Calibration:
    """The ``--calibration`` file; without one, the simulator's (``sim`` camera) or the record's (``replay``)."""
    if calibration:
        return load_calibration(calibration)
    if camera == "sim":
        return sim_calibration()
    if camera == "replay" and camera_options.get("path"):
        return load_calibration(Path(str(camera_options["path"])) / "calibration.yaml")
    raise IosgError(f"camera {camera!r} needs a calibration file", source="--calibration",
                    fix="give --calibration FILE (see README, 'Running on a real arm'; 'iosg calibrate sim --out FILE' "
                        "writes an example)")


def open_camera(name: str, options: dict, context: DriverContext):
    return create_driver(CAMERAS, name, context, options)


def open_robot(name: str, options: dict, context: DriverContext):
    return create_driver(ROBOTS, name, context, options)


def check_real_perception(segmenter: str, similarity: str) -> None:
    """Refuse backends that need simulator ground truth (the oracles): a real camera has none."""
    from iosg_cli.perception import SEGMENTERS, SIMILARITY
    from iosg_cli.perception.segmenters import OracleSegmenter
    from iosg_cli.perception.similarity import OracleSimilarity

    for registry, name, oracle, option in ((SEGMENTERS, segmenter, OracleSegmenter, "--segmenter"),
                                           (SIMILARITY, similarity, OracleSimilarity, "--similarity")):
        if registry.get(name) is oracle:
            raise IosgError(f"{registry.kind} {name!r} needs the simulator's ground truth", source=option,
                            fix="use depth (segmenter) and tsn or color-hist (similarity) with run-real")


def close_drivers(*drivers) -> None:
    """Stop and close drivers that are open, never raising (setting up the run failed)."""
    for driver in drivers:
        if driver is None:
            continue
        for step in (getattr(driver, "stop", None), driver.close):
            try:
                if step is not None:
                    step()
            except Exception:
                pass


def policy_options(policy: str, model: str | None, tau: float | None, device: str, avoid_failed: bool) -> dict:
    """The options a policy takes (``--model``, ``--tau``, ... only for learned policies), checked and resolved."""
    from iosg_cli.policy import POLICIES

    factory = POLICIES.get(policy)
    if not getattr(factory, "learned", False):
        for given, option in ((model, "--model"), (tau, "--tau")):
            if given is not None:
                raise IosgError(f"policy {policy!r} takes no {option}", source=option,
                                fix="use it with iosg-coordinator or gti-coordinator")
        return {}
    from iosg_cli.models.device import check_device
    from iosg_cli.policy.coordinator import resolve_bundle

    check_device(device)
    folder = resolve_bundle(model)
    return {"model": str(folder), "tau": tau, "device": device, "avoid_failed": avoid_failed}


__all__ = ["resolve_calibration", "open_camera", "open_robot", "policy_options", "check_real_perception",
           "close_drivers"]
