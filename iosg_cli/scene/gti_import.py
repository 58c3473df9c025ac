"""Importer for the test-case text formats of GTI and VPG.

One object per line, in one of two variants told apart by their columns:

- GTI, 8 columns: ``LABEL MESH x y z a b c``. LABEL is a colour name
  (``block`` is the grey obstacle; the single coloured object of a GTI case
  is the target).
- VPG, 10 columns: ``MESH r g b x y z a b c`` with the colour as floats in
  0-1; the target is given by its line number (``--target LINE``).

MESH is a file in the mesh folder the user passes, the position is in that
simulator's frame (x in [-0.724, -0.276]: add 1.0 to land in ours) and the
angles are Euler angles with R = Rx(a) * Ry(b) * Rz(c). The pose is that of
the simulator's shape frame, whose axes are a signed permutation P of the mesh
file's: world = R * P * v + t. P is recovered per mesh file from the cases
themselves (``mesh_frames``) unless given or kept as the identity. A case's
task (its success rule) is the one its file name says, else the one given
(``case_tasks``). Mesh files must lie inside the mesh folder, links followed.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iosg_cli.errors import IosgError, SceneError
from iosg_cli.scene.colors import PALETTE, parse_color
from iosg_cli.scene.quote import quote
from iosg_cli.scene.mesh_frames import (
    AxisRotation,
    FrameConfig,
    FrameResult,
    PlacedObject,
    load_mesh_shape,
    matrix_to_quaternion,
    parse_rotation,
    recover_frames,
)
from iosg_cli.scene.schema import ObjectSpec, Scene, TASKS
from iosg_cli.types import Workspace

X_OFFSET = 1.0
MESH_SCALE_RANGE = (1e-4, 100.0)     # the scene schema's range for an object's 'scale'
GTI_COLUMNS = "LABEL MESH x y z a b c"
VPG_COLUMNS = "MESH r g b x y z a b c"


@dataclass
class GtiObject:
    line: int
    label: str                               # palette name (GTI); "" in VPG cases
    mesh: str
    position: tuple[float, float, float]
    angles: tuple[float, float, float]
    color: tuple[float, float, float] | None = None   # floats in 0-1


@dataclass
class GtiCase:
    path: Path
    format: str                              # gti | vpg
    objects: list[GtiObject] = field(default_factory=list)


def _numbers(parts: list[str], path: Path, number: int, what: str) -> list[float]:
    try:
        values = [float(v) for v in parts]
    except ValueError:
        raise SceneError(f"{what} must be numbers", source=str(path), field=f"line {number}",
                         fix=f"write {what} as decimal numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise SceneError(f"{what} must be finite", source=str(path), field=f"line {number}",
                         fix="replace nan / inf values")
    return values


def parse_gti_case(path: str | Path) -> GtiCase:
    """Read a case file of either variant; errors name the line and the fix."""
    from iosg_cli.scene.safe_yaml import read_text_file

    path = Path(path)
    if path.is_dir():
        raise SceneError("is a folder, not a test case file", source=str(path),
                         fix="give the .txt case file (import-gti also takes folders of cases)")
    if not path.is_file():
        raise SceneError("test case file not found", source=str(path), fix="check the path to the .txt case")
    case = GtiCase(path, "")
    for number, raw in enumerate(read_text_file(path, "test case").splitlines(), start=1):
        text = raw.strip()
        if not text or text.startswith("#"):
            continue
        parts = text.split()
        fmt = {8: "gti", 10: "vpg"}.get(len(parts))
        if fmt is None or (case.format and fmt != case.format):
            expected = {"gti": f"8 columns '{GTI_COLUMNS}'", "vpg": f"10 columns '{VPG_COLUMNS}'"}
            if case.format:
                message = (f"expected {expected[case.format]} like the case's first object, found {len(parts)}")
            else:
                message = (f"expected 8 columns '{GTI_COLUMNS}' (GTI) or 10 columns '{VPG_COLUMNS}' (VPG), "
                           f"found {len(parts)}")
            raise SceneError(message, source=str(path), field=f"line {number}",
                             fix="write one object per line; all lines of a case in the same variant")
        case.format = fmt
        if fmt == "gti":
            label, mesh = parts[0].lower(), parts[1]
            if label not in PALETTE:
                raise SceneError(f"unknown label {quote(parts[0])}", source=str(path), field=f"line {number}",
                                 fix=f"use block or a colour: {', '.join(sorted(PALETTE))}")
            values = _numbers(parts[2:], path, number, "position and angles")
            color = parse_color(label)
        else:
            label, mesh = "", parts[0]
            color = tuple(_numbers(parts[1:4], path, number, "the colour r g b"))
            if not all(0.0 <= c <= 1.0 for c in color):
                raise SceneError(f"colour {list(color)} is outside 0-1", source=str(path), field=f"line {number}",
                                 fix="write r g b as floats between 0 and 1 (divide 0-255 values by 255)")
            values = _numbers(parts[4:], path, number, "position and angles")
        check_mesh_name(mesh, path, number)
        case.objects.append(GtiObject(number, label, mesh, tuple(values[:3]), tuple(values[3:]), color))
    if not case.objects:
        raise SceneError("the case has no objects", source=str(path), fix="give a file with one object per line")
    return case


def check_mesh_name(name: str, case: Path, line: int) -> None:
    """Refuse a mesh name that leaves the mesh folder (absolute, or going up with '..'), citing the case line."""
    if Path(name).is_absolute():
        problem = "is an absolute path"
    elif ".." in Path(name).parts:
        problem = "leaves the mesh folder with '..'"
    elif name.startswith("~"):
        problem = "starts with '~' (a home folder)"
    else:
        return
    raise SceneError(f"mesh {quote(name, 400)} {problem}: mesh names are files inside --mesh-dir", source=str(case),
                     field=f"line {line}", fix="name the mesh file relative to --mesh-dir, e.g. 3.obj or blocks/3.obj")


def euler_xyz_matrix(a: float, b: float, c: float) -> np.ndarray:
    """R = Rx(a) * Ry(b) * Rz(c)."""
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rx @ ry @ rz


def euler_xyz_to_quaternion(a: float, b: float, c: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of R = Rx(a) * Ry(b) * Rz(c)."""
    return matrix_to_quaternion(euler_xyz_matrix(a, b, c))


def choose_target(case: GtiCase, target: str | None) -> GtiObject:
    """The target object: the single coloured one (GTI), or the one ``--target`` names."""
    source = str(case.path)
    if target is not None:
        if target.isascii() and target.isdigit():
            chosen = [o for o in case.objects if o.line == int(target)]
        elif case.format == "vpg":
            raise SceneError(f"--target {quote(target)} is not a line number", source=source,
                             fix="VPG-format cases have no colour names: give the target's line number")
        else:
            chosen = [o for o in case.objects if o.label == target.lower()]
        if len(chosen) != 1:
            raise SceneError(f"--target {quote(target)} matches {len(chosen)} objects", source=source,
                             fix="give a line number or a colour that appears exactly once")
        return chosen[0]
    if case.format == "vpg":
        raise SceneError("a VPG-format case does not mark its target", source=source,
                         fix="pass --target with the target's line number")
    coloured = [o for o in case.objects if o.label != "block"]
    if len(coloured) != 1:
        raise SceneError(f"the case has {len(coloured)} coloured objects, so the target is ambiguous",
                         source=source, fix="pass --target with the target's line number or colour")
    return coloured[0]


TASK_IN_NAME = re.compile(r"(?<![a-z])(coordination|exploration|search[-_ ]?and[-_ ]?grasp)(?![a-z])")


def task_from_name(path: str | Path) -> str | None:
    """The task a case's file name says (``coordination-03.txt``, ``exploration-10-obj.txt``), else None.

    A name that says two different tasks says none.
    """
    found = {re.sub(r"[-_ ]", "", m.group(1)) for m in TASK_IN_NAME.finditer(Path(path).stem.lower())}
    found = {"search-and-grasp" if t == "searchandgrasp" else t for t in found}
    return found.pop() if len(found) == 1 else None


def some_of(names: list[str], shown: int = 3) -> str:
    """The first ``shown`` of ``names``, comma-separated, and how many more there are."""
    return ", ".join(names[:shown]) + (f" and {len(names) - shown} more" if len(names) > shown else "")


def case_tasks(cases: list[GtiCase], task: str | None) -> list[str]:
    """Each case's task: the one its file name says, else ``task`` (--task), which must not contradict a name.

    A case whose name says no task needs ``task``: it decides which success rule the case is judged by.
    """
    if task is not None and task not in TASKS:
        raise SceneError(f"unknown task {quote(task)}", source="--task", fix=f"use one of: {', '.join(TASKS)}")
    named = [task_from_name(case.path) for case in cases]
    if task is None:
        silent = [case.path.name for case, t in zip(cases, named) if t is None]
        if silent:
            raise SceneError(f"needed: the file name{'s' if len(silent) > 1 else ''} of {some_of(silent)} "
                             f"{'do' if len(silent) > 1 else 'does'} not say the task", source="--task",
                             fix=f"pass --task ({', '.join(TASKS)}), the task the cases are judged by, or name the "
                                 "case files coordination-*.txt / exploration-*.txt")
        return named
    clash = [f"{case.path.name} says {t}" for case, t in zip(cases, named) if t is not None and t != task]
    if clash:
        raise SceneError(f"{task} contradicts the case file name{'s' if len(clash) > 1 else ''}: {some_of(clash)}",
                         source="--task",
                         fix="leave --task out to take each case's task from its name, or import the cases of "
                             "each task in a call of their own")
    return [task] * len(cases)


@dataclass
class ImportOptions:
    task: str | None = None               # None: from each case's file name (see ``case_tasks``)
    target: str | None = None
    mesh_scale: float = 1.0
    mesh_frames: tuple[str, ...] = ()     # "MESH=ROTATION" overrides
    as_is: bool = False                   # P = identity for every mesh not overridden
    frames: FrameConfig = field(default_factory=FrameConfig)


@dataclass
class GtiImport:
    scenes: list[Scene]
    frames: FrameResult
    mesh_files: list[Path]
    texts: list[str] = field(default_factory=list)    # each scene's YAML, checked by the scene loader


def mesh_files(cases: list[GtiCase], mesh_dir: str | Path) -> list[Path]:
    """The mesh files the cases use (checked to exist, and to lie inside ``mesh_dir`` once links are followed)."""
    mesh_dir = Path(mesh_dir)
    if not mesh_dir.is_dir():
        raise SceneError("mesh folder not found", source=str(mesh_dir), fix="pass --mesh-dir with the block meshes")
    root = mesh_dir.resolve()
    found: list[Path] = []
    for case in cases:
        for o in case.objects:
            check_mesh_name(o.mesh, case.path, o.line)
            path = mesh_dir / o.mesh
            if not _is_file(path):
                raise SceneError(f"mesh {quote(o.mesh)} not found in {mesh_dir}", source=str(case.path),
                                 field=f"line {o.line}",
                                 fix="pass --mesh-dir with the folder that holds the case's mesh files")
            if path in found:
                continue
            real = path.resolve()
            if not real.is_relative_to(root):
                raise SceneError(f"mesh {quote(o.mesh)} is a link to {quote(str(real), 400)}, outside --mesh-dir "
                                 f"{mesh_dir}", source=str(case.path), field=f"line {o.line}",
                                 fix="copy the mesh file into --mesh-dir, or pass the folder that holds it as "
                                     "--mesh-dir")
            found.append(path)
    return found


def _is_file(path: Path) -> bool:
    """``path.is_file()``, False for names the system refuses (too long)."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def find_case_files(paths: list[Path]) -> list[Path]:
    """Case files given directly or as folders of ``.txt`` cases, each once, in order."""
    files: list[Path] = []
    for path in map(Path, paths):
        if path.is_dir():
            found = sorted(path.glob("*.txt"))
            if not found:
                raise IosgError("the folder holds no .txt test case", source=str(path),
                                fix="give case files or a folder of .txt cases")
            files.extend(found)
        else:
            files.append(path)
    unique: list[Path] = []
    for f in files:
        if f.resolve() not in {u.resolve() for u in unique}:
            unique.append(f)
    return unique


def output_paths(cases: list[Path], out: Path) -> list[Path]:
    """Scene file per case: ``out`` itself for one case, else ``out/<case name>.yaml`` (``out`` a folder)."""
    out = Path(out)
    if len(cases) == 1 and not out.is_dir():
        return [out]
    if out.exists() and not out.is_dir():
        raise IosgError(f"{out} is a file, but {len(cases)} cases need a folder", source="--out",
                        fix="give a folder for --out (it is created if missing)")
    outputs = [out / f"{c.stem}.yaml" for c in cases]
    dup = next((o for o in outputs if outputs.count(o) > 1), None)
    if dup is not None:
        raise IosgError(f"two cases would both be written to {dup}", source="CASES",
                        fix="give cases with different file names")
    return outputs


def _mesh_key(path: Path, scale: float) -> str:
    """One mesh file at one scale: the unit that gets one frame rotation (``MeshShape.key``)."""
    return f"{Path(path).resolve()}@{scale}"


def _given_frames(entries, cases: list[GtiCase], mesh_dir: Path, scale: float) -> dict[str, AxisRotation]:
    """``MESH=ROTATION`` entries by mesh key; a name matching several files, or two rotations for one, is an error.

    MESH is matched first as a path (as the cases write it, from the mesh folder), then as a bare file name.
    """
    written: dict[str, set[str]] = {}
    for case in cases:
        for o in case.objects:
            written.setdefault(_mesh_key(mesh_dir / o.mesh, scale), set()).add(o.mesh)
    given: dict[str, AxisRotation] = {}
    source: dict[str, str] = {}
    for entry in entries:
        mesh, sep, rotation = entry.rpartition("=")
        mesh = mesh.strip()
        if not sep or not mesh:
            raise IosgError(f"bad value {entry!r}", source="--mesh-frame",
                            fix="write MESH=ROTATION, e.g. --mesh-frame 3.obj=x,-z,y")
        keys = [k for k in written if k == _mesh_key(mesh_dir / mesh, scale)]
        if not keys:
            keys = [k for k, names in written.items() if mesh in {Path(n).name for n in names}]
        if not keys:
            known = sorted(min(n, key=len) for n in written.values())
            raise IosgError(f"no case uses a mesh {mesh!r}", source="--mesh-frame",
                            fix=f"name one of the meshes the cases use: {', '.join(known)}")
        if len(keys) > 1:
            files = sorted(min(written[k], key=len) for k in keys)
            raise IosgError(f"{mesh!r} names {len(keys)} different mesh files: {', '.join(files)}",
                            source="--mesh-frame",
                            fix=f"write the mesh with its folder as the cases do, e.g. --mesh-frame {files[0]}=...")
        key, rot = keys[0], parse_rotation(rotation, "--mesh-frame")
        if key in given and given[key] != rot:
            raise IosgError(f"two rotations for mesh {min(written[key], key=len)}: {source[key]!r} and {entry!r}",
                            source="--mesh-frame", fix="give each mesh file one --mesh-frame")
        given[key], source[key] = rot, entry
    return given


def check_mesh_scale(scale) -> float:
    """The extra mesh scale, checked against the scene schema's range before any mesh is prepared."""
    lo, hi = MESH_SCALE_RANGE
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not math.isfinite(scale) \
            or not lo <= scale <= hi:
        raise IosgError(f"mesh scale {quote(scale)} is not a finite number between {lo:g} and {hi:g}",
                        source="--mesh-scale", fix="give a factor such as 1 (the default: file units are detected)")
    return float(scale)


def scene_text(scene: Scene, case: GtiCase, out_dir: Path | None = None) -> str:
    """The scene's YAML, read back with the scene loader's checks; an error names the case file and line."""
    import yaml

    from iosg_cli.scene.loader import dump_scene, scene_from_dict

    text = dump_scene(scene)
    base = Path(out_dir).resolve() if out_dir else Path.cwd()
    data = yaml.safe_load(text)
    for obj in data.get("objects", []):   # the folder may not exist yet: "out/../meshes" is resolved by hand
        if isinstance(obj, dict) and isinstance(obj.get("mesh"), str):
            obj["mesh"] = os.path.normpath(base / obj["mesh"])
    try:
        scene_from_dict(data, base / f"{scene.name}.yaml")
    except SceneError as exc:
        raise _case_error(exc, case, scene.workspace) from None
    return text


def _case_error(exc: SceneError, case: GtiCase, ws: Workspace) -> SceneError:
    """A scene loader error said in terms of the case: its file, its line, the case's own coordinates."""
    found = re.match(r"objects\[(\d+)\](?:\.(\w+))?", exc.field or "")
    if found is None or int(found.group(1)) >= len(case.objects):
        return SceneError(exc.message, source=str(case.path), field=exc.field, fix=exc.fix)
    o, what = case.objects[int(found.group(1))], found.group(2)
    message, fix = exc.message, exc.fix
    x, y, _ = o.position
    if what == "position" and not ws.contains_xy(x + X_OFFSET, y):
        message = (f"position x {x:g}, y {y:g} is outside the workspace x [{ws.x[0] - X_OFFSET:g}, "
                   f"{ws.x[1] - X_OFFSET:g}], y [{ws.y[0]:g}, {ws.y[1]:g}]")
        fix = (f"the case's x and y must lie in the workspace (x in that simulator's frame, {X_OFFSET:g} "
               "less than ours): move the object or fix the number")
    elif what and what != "position" and not message.startswith(f"{what} "):
        message = f"{what}: {message}"
    return SceneError(message, source=str(case.path), field=f"line {o.line}", fix=fix)


def import_gti_cases(cases: list[GtiCase], mesh_dir: str | Path, options: ImportOptions | None = None,
                     out_dirs: list[Path | None] | None = None) -> GtiImport:
    """Convert parsed cases into Scenes, with the mesh frames chosen jointly over all of them.

    Mesh paths in a scene are relative to its ``out_dirs`` entry when given (absolute otherwise). Every
    scene is dumped and read back with the scene loader's checks, before any mesh is prepared and again at
    the end (errors name the case file and line); ``texts`` holds the checked YAML, ready to be written.
    """
    options = options or ImportOptions()
    mesh_dir = Path(mesh_dir)
    scale = check_mesh_scale(options.mesh_scale)
    tasks = case_tasks(cases, options.task)
    files = mesh_files(cases, mesh_dir)
    targets = [choose_target(case, options.target) for case in cases]
    given = _given_frames(options.mesh_frames, cases, mesh_dir, scale)
    out_dirs = out_dirs or [None] * len(cases)
    keys = [[_mesh_key(mesh_dir / o.mesh, scale) for o in case.objects] for case in cases]
    # every scene passes the loader's checks (the rotations do not change that) before any mesh is prepared
    identity = FrameResult()
    for case, target, case_keys, out_dir, task in zip(cases, targets, keys, out_dirs, tasks):
        scene_text(_scene(case, target, case_keys, identity, mesh_dir, scale, task, out_dir), case, out_dir)
    shapes, placed = {}, []
    for case, case_keys in zip(cases, keys):
        for k, (o, key) in enumerate(zip(case.objects, case_keys)):
            if key not in shapes:
                shapes[key] = load_mesh_shape(mesh_dir / o.mesh, o.mesh, scale)
            x, y, z = o.position
            placed.append(PlacedObject(str(case.path), _object_name(case, o, k), key,
                                       np.array([x + X_OFFSET, y, z]), euler_xyz_matrix(*o.angles)))
    frames = recover_frames(shapes, placed, given, recover=not options.as_is, config=options.frames)
    scenes = [_scene(case, target, case_keys, frames, mesh_dir, scale, task, out_dir)
              for case, target, case_keys, out_dir, task in zip(cases, targets, keys, out_dirs, tasks)]
    texts = [scene_text(scene, case, out_dir) for scene, case, out_dir in zip(scenes, cases, out_dirs)]
    return GtiImport(scenes, frames, files, texts)


def _scene(case: GtiCase, target: GtiObject, keys: list[str], frames: FrameResult, mesh_dir: Path, scale: float,
           task: str, out_dir: Path | None) -> Scene:
    """One case as a Scene, each mesh turned by its frame rotation (identity where ``frames`` has none)."""
    specs = []
    for k, (o, key) in enumerate(zip(case.objects, keys)):
        path = (mesh_dir / o.mesh).resolve()
        shown = os.path.relpath(path, Path(out_dir).resolve()) if out_dir else str(path)
        x, y, z = o.position
        turn = frames.rotation(key).matrix if key in frames.choices else np.eye(3)
        rot = euler_xyz_matrix(*o.angles) @ turn
        specs.append(ObjectSpec(name=_object_name(case, o, k), mesh=shown, color=o.color,
                                position=(x + X_OFFSET, y, z), quaternion=matrix_to_quaternion(rot),
                                scale=scale, target=o is target))
    variant = "GTI" if case.format == "gti" else "VPG"
    return Scene(name=case.path.stem, task=task, objects=specs,
                 description=f"imported from {case.path.name} ({variant} test-case format)")


def write_scene_files(texts: list[str], paths: list[Path]) -> list[Path]:
    """Write each checked scene text to its path (all of them, or none: see ``atomic_write_texts``)."""
    from iosg_cli.fileio import atomic_write_texts

    atomic_write_texts(list(zip(map(Path, paths), texts, strict=True)))
    return [Path(p) for p in paths]


def _object_name(case: GtiCase, o: GtiObject, k: int) -> str:
    return f"{o.label}{k}" if case.format == "gti" else f"object{k}"


def gti_scene(case: str | Path, mesh_dir: str | Path, task: str | None = None, name: str | None = None,
              target: str | None = None, out_dir: str | Path | None = None, mesh_scale: float = 1.0,
              mesh_frames: tuple[str, ...] = (), as_is: bool = False) -> Scene:
    """Convert one case file into a Scene (mesh paths relative to ``out_dir`` when given).

    ``task`` None: the task the file name says (``case_tasks``).
    """
    options = ImportOptions(task=task, target=target, mesh_scale=mesh_scale, mesh_frames=tuple(mesh_frames),
                            as_is=as_is)
    if not Path(mesh_dir).is_dir():
        raise SceneError("mesh folder not found", source=str(mesh_dir), fix="pass --mesh-dir with the block meshes")
    scene = import_gti_cases([parse_gti_case(case)], mesh_dir, options,
                             [Path(out_dir) if out_dir else None]).scenes[0]
    if name:
        scene.name = name
    return scene
