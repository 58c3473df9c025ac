"""``iosg gen-data``: render the one-shot matching dataset from the simulator.

On disk (``DATA/``)::

    iosg-data.json        {"command": "gen-data", "version", "config"}: the folder is a dataset, made so
    index.json            {"version", "config", "objects": [{"id", "family", "split", "file", "views", "refs"}]}
    objects/<id>.npz      views_rgb (N, s, s, 3) uint8, views_depth (N, s, s) float16, views_mask (N, s, s) bool,
                          refs_rgb / refs_depth / refs_mask likewise, meta (JSON text)

``views`` are crops of the object's segment in random clutter (poses,
neighbours of its own clutter group (its split, or its family within the
split) and lighting change per view); ``refs`` are crops of it alone in
other poses (the reference images). One file per object,
written atomically: an interrupted run resumes where it stopped. A rerun
keeps the folder's rendering settings (another ``--views``, say, is refused),
and a folder gen-data did not make is never written in.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from iosg_cli.data.catalog import CatalogObject, placed
from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_bytes, atomic_write_json, read_marker, safe_file_name

FORMAT_VERSION = 1
MARKER = "iosg-data.json"        # {"command": "gen-data", "version", "config"}: written before the first object
OPTIONS = {"views_per_object": "--views", "refs_per_object": "--refs", "crop_size": "--crop-size", "seed": "--seed"}


@dataclass(frozen=True)
class GenDataConfig:
    views_per_object: int = 10
    refs_per_object: int = 3
    distractors: int = 5
    crop_size: int = 32
    min_visible_px: int = 100
    seed: int = 0

    def digest(self) -> str:
        return hashlib.sha1(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:12]


def _light(rng) -> tuple[float, float, float]:
    a = rng.uniform(0, 2 * math.pi)
    return (float(math.cos(a) * rng.uniform(0.1, 0.8)), float(math.sin(a) * rng.uniform(0.1, 0.8)), 1.0)


def _render_crop(env, body: int, rng, crop_size: int, min_px: int):
    from iosg_cli.perception.crops import crop_segment
    from iosg_cli.sim.camera import render

    rgb, depth, seg = render(env.p, env.camera, light_direction=_light(rng))
    mask = seg == body
    if mask.sum() < min_px:
        return None
    return crop_segment(rgb, depth, mask, crop_size)


def _one_view(obj: CatalogObject, others: list[CatalogObject], rng, cfg: GenDataConfig, alone: bool):
    from iosg_cli.scene.schema import JitterSpec, Scene
    from iosg_cli.sim.env import SimConfig, TabletopEnv

    specs = [placed(obj, (0.5 + rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.06), float(rng.uniform(-math.pi, math.pi)))]
    if not alone:
        for k, other in enumerate(rng.choice(len(others), size=min(cfg.distractors, len(others)), replace=False)):
            spec = placed(others[int(other)], (0.5 + rng.uniform(-0.14, 0.14), rng.uniform(-0.14, 0.14), 0.1 + 0.04 * k),
                          float(rng.uniform(-math.pi, math.pi)))
            specs.append(spec)
    names = set()
    for k, s in enumerate(specs):
        s.name = f"{s.name}-{k}" if s.name in names else s.name
        names.add(s.name)
    specs[0].target = True
    scene = Scene(name="gen", objects=specs, jitter=JitterSpec(0.0, 0.0))
    from iosg_cli.errors import IosgError

    with TabletopEnv(SimConfig(settle_time=0.6)) as env:
        try:
            env.load(scene, rng, reference=False)
        except IosgError:
            if alone:
                raise
            return None            # a neighbour the simulator cannot load: try other neighbours
        target = env.target
        if target is None:
            return None
        return _render_crop(env, target.body, rng, cfg.crop_size, cfg.min_visible_px if not alone else 20)


def _stack(crops):
    return (np.stack([c.rgb for c in crops]).astype(np.uint8), np.stack([c.rel_depth for c in crops]).astype(np.float16),
            np.stack([c.mask for c in crops]).astype(bool))


def object_file(out_dir: Path, obj: CatalogObject) -> Path:
    return out_dir / "objects" / f"{safe_file_name(obj.id)}.npz"


def up_to_date(path: Path, cfg: GenDataConfig) -> dict | None:
    """The crop counts of an object file made with ``cfg``; None when it is missing, stale or unreadable."""
    if not path.exists():
        return None
    try:
        with np.load(path) as data:
            meta = json.loads(str(data["meta"]))
        if meta.get("config") == cfg.digest():
            return {"views": meta["views"], "refs": meta["refs"]}
    except Exception:   # unreadable leftovers are made again
        pass
    return None


def render_object(obj: CatalogObject, others: list[CatalogObject], cfg: GenDataConfig) -> tuple[dict, bytes | None]:
    """All crops of one object: ({"views", "refs"[, "skipped"]}, the .npz file's bytes or None)."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, zlib.crc32(obj.id.encode())]))

    def collect(count: int, alone: bool) -> list:
        crops = []
        for _ in range(count * 3):          # a view can fail (object hidden, neighbour unloadable)
            if len(crops) >= count:
                break
            crop = _one_view(obj, others, rng, cfg, alone=alone)
            if crop is not None:
                crops.append(crop)
        return crops

    views = collect(cfg.views_per_object, alone=False)
    refs = collect(cfg.refs_per_object, alone=True)
    if not views or not refs:
        return {"views": 0, "refs": 0, "skipped": "never visible enough"}, None
    vr, vd, vm = _stack(views)
    rr, rd, rm = _stack(refs)
    meta = json.dumps({"config": cfg.digest(), "views": len(views), "refs": len(refs), "id": obj.id})
    buf = io.BytesIO()
    np.savez_compressed(buf, views_rgb=vr, views_depth=vd, views_mask=vm, refs_rgb=rr, refs_depth=rd, refs_mask=rm,
                        meta=np.array(meta))
    return {"views": len(views), "refs": len(refs)}, buf.getvalue()


def entry_of(obj: CatalogObject, out_dir: Path) -> dict:
    entry = {"id": obj.id, "family": obj.family, "split": obj.split,
             "file": str(object_file(out_dir, obj).relative_to(out_dir))}
    if obj.spec.scale != 1.0:
        entry["scale"] = obj.spec.scale
    return entry


def generate_object(obj: CatalogObject, others: list[CatalogObject], cfg: GenDataConfig, out_dir: Path) -> dict:
    """All crops of one object, written to its file; returns its index entry (no work if the file is up to date)."""
    path = object_file(out_dir, obj)
    done = up_to_date(path, cfg)
    if done is not None:
        return {**entry_of(obj, out_dir), **done}
    counts, data = render_object(obj, others, cfg)
    if data is not None:
        atomic_write_bytes(path, data)
    return {**entry_of(obj, out_dir), **counts}


def with_paths(obj: CatalogObject, path: Callable) -> CatalogObject:
    """``obj`` with its files (URDF, mesh, texture image) passed through ``path``."""
    from dataclasses import replace

    spec = obj.spec
    texture = spec.texture
    if texture is not None and texture.path:
        texture = replace(texture, path=path(texture.path))
    return replace(obj, spec=replace(spec, urdf=path(spec.urdf), mesh=path(spec.mesh), texture=texture))


def catalog_files(objects: list[CatalogObject]) -> list[Path]:
    """The files remote workers need: every object's files (``object_files``), once."""
    from iosg_cli.evaluation.inputs import object_files

    return sorted({f for o in objects for f in object_files(o.spec)})


def _render_job(job, view) -> tuple[dict, bytes | None]:
    from iosg_cli.errors import IosgError

    obj, others, cfg = job
    obj, others = with_paths(obj, view.path), [with_paths(o, view.path) for o in others]
    try:
        return render_object(obj, others, cfg)
    except IosgError as exc:   # an object the simulator cannot load is reported, not fatal
        return {"views": 0, "refs": 0, "skipped": str(exc).splitlines()[0]}, None


def dataset_recipe(out_dir: str | Path) -> dict | None:
    """The rendering settings a dataset folder was made with (its marker, or the index.json an earlier version
    wrote); None for a folder gen-data did not make."""
    out_dir = Path(out_dir)
    marker = read_marker(out_dir / MARKER)
    if marker and marker.get("command") == "gen-data" and isinstance(marker.get("config"), dict):
        return marker["config"]
    index = read_marker(out_dir / "index.json")
    if index and "version" in index and isinstance(index.get("config"), dict) \
            and isinstance(index.get("objects"), list):
        return index["config"]
    return None


def _setting_text(name: str, value) -> str:
    return f"{OPTIONS[name]} {value}" if name in OPTIONS else f"{name} = {value!r}"


def check_dataset_folder(out_dir: Path, cfg: GenDataConfig) -> None:
    """Refuse an output folder gen-data did not make, and a dataset made with other rendering settings."""
    from iosg_cli.run_lock import refuse_foreign_folder

    recipe = dataset_recipe(out_dir)
    refuse_foreign_folder(out_dir, recipe is not None, "--out", "the dataset folder is a file",
                          "the folder exists and was not made by 'iosg gen-data'",
                          "give a new or empty folder for --out (nothing in this one is changed)")
    if recipe is None:                              # a new or empty folder
        return
    source = out_dir / (MARKER if (out_dir / MARKER).is_file() else "index.json")
    for name, new in asdict(cfg).items():
        old = recipe.get(name, new)
        if old != new:
            option = OPTIONS.get(name, name)
            raise IosgError(f"this dataset was made with {_setting_text(name, old)}, not {_setting_text(name, new)}",
                            source=str(source), field=name,
                            fix=f"rerun with {_setting_text(name, old)} (or leave {option} out: a dataset keeps "
                                f"its own), or give a new --out folder")


def generate(out_dir: str | Path, catalog: list[CatalogObject], cfg: GenDataConfig, workers: int = 1,
             progress: Callable[[dict], None] | None = None, executor=None) -> dict:
    """Generate (or complete) a dataset; object files are written by this process as they arrive (a rerun
    resumes), index.json last. ``executor``: an ``ExecutorConfig`` (default: ``workers`` local processes).

    The folder is locked while it is written (``run_lock``); one gen-data did not make, or a dataset made
    with other rendering settings, is refused before anything is written (``check_dataset_folder``)."""
    from iosg_cli.run_lock import folder_lock

    out_dir = Path(out_dir)
    ids = [o.id for o in catalog]
    dup = next((i for i in ids if ids.count(i) > 1), None)
    if dup:
        raise IosgError(f"object id {dup!r} appears twice", fix="give each object folder a distinct name")
    check_dataset_folder(out_dir, cfg)
    with folder_lock(out_dir, "gen-data", "--out"):
        check_dataset_folder(out_dir, cfg)          # again, holding the folder
        atomic_write_json(out_dir / MARKER, {"command": "gen-data", "version": FORMAT_VERSION, "config": asdict(cfg)})
        return _generate(out_dir, catalog, cfg, workers, progress, executor)


def _generate(out_dir: Path, catalog: list[CatalogObject], cfg: GenDataConfig, workers: int, progress,
              executor) -> dict:
    (out_dir / "objects").mkdir(parents=True, exist_ok=True)
    ids = [o.id for o in catalog]
    by_split: dict[str, list[CatalogObject]] = {}
    by_group: dict[str, list[CatalogObject]] = {}
    for o in catalog:
        by_split.setdefault(o.split, []).append(o)
        by_group.setdefault(o.clutter_group, []).append(o)
    from iosg_cli.parallel.shipping import driver_path

    absolute = {o.id: with_paths(o, driver_path) for o in catalog}  # a worker has another working folder
    entries: dict[int, dict] = {}
    jobs, slots = [], []
    for k, o in enumerate(catalog):
        done = up_to_date(object_file(out_dir, o), cfg)
        if done is not None:
            entries[k] = {**entry_of(o, out_dir), **done}
            if progress:
                progress(entries[k])
            continue
        neighbours = [absolute[x.id] for x in by_group[o.clutter_group] if x.id != o.id]
        jobs.append((absolute[o.id], neighbours, cfg))
        slots.append(k)

    def store(j: int, result) -> None:      # on the driver, as each object arrives: a rerun resumes from here
        k = slots[j]
        counts, data = result
        if data is not None:
            atomic_write_bytes(object_file(out_dir, catalog[k]), data)
        entries[k] = {**entry_of(catalog[k], out_dir), **counts}
        if progress:
            progress(entries[k])

    from iosg_cli.parallel.executor import ExecutorConfig, make_executor

    with make_executor(executor or ExecutorConfig(workers=workers)) as pool:
        files = catalog_files(list(absolute.values())) if pool.backend == "ray" and jobs else []
        pool.map(_render_job, jobs, files, store)
    entries = [entries[k] for k in range(len(catalog))]
    index = {"version": FORMAT_VERSION, "config": asdict(cfg), "objects": entries,
             "splits": {s: sum(1 for e in entries if e["split"] == s and e["views"]) for s in sorted(by_split)}}
    existing = out_dir / "index.json"
    if existing.exists():   # keep entries of other splits made by earlier runs into the same folder
        try:
            old = json.loads(existing.read_text())
            kept = [e for e in old.get("objects", []) if e["id"] not in set(ids)]
            index["objects"] = kept + entries
            index["splits"] = {}
            for e in index["objects"]:
                if e.get("views"):
                    index["splits"][e["split"]] = index["splits"].get(e["split"], 0) + 1
        except (json.JSONDecodeError, KeyError):
            pass
    atomic_write_json(existing, index)
    return index
