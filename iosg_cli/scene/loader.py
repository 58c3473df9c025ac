"""YAML <-> Scene, with validation that names the file, the field and the fix."""

from __future__ import annotations

import difflib
import glob
import math
from collections import Counter
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import yaml

from iosg_cli.errors import IosgError, SceneError
from iosg_cli.scene.colors import parse_color
from iosg_cli.scene.quote import quote
from iosg_cli.scene.safe_yaml import load_yaml_file
from iosg_cli.scene.schema import GENERATOR_LAYOUTS, TASKS, GeneratorSpec, JitterSpec, ObjectSpec, ReferenceSpec, Scene
from iosg_cli.sim.camera import CameraSpec
from iosg_cli.sim.shapes import SHAPES
from iosg_cli.sim.textures import TEXTURE_KINDS, TextureSpec
from iosg_cli.types import Workspace

SCENE_SUFFIXES = (".yaml", ".yml")


class YamlSection:
    """Reads one mapping of the YAML, tracking the dotted field path for errors (of type ``error_type``)."""

    error_type: type[IosgError] = SceneError

    def __init__(self, data: Any, path: str, source: str, allowed: tuple[str, ...]):
        self.source, self.path = source, path
        if not isinstance(data, dict):
            raise self.error(f"must be a mapping, got {type(data).__name__}",
                             "write it as 'key: value' lines", field=path or "<top level>")
        self.data = data
        unknown = [k for k in data if k not in allowed]
        if unknown:
            key = unknown[0]
            name = key if isinstance(key, str) and len(key) <= 40 else quote(key, 40)
            close = difflib.get_close_matches(name, allowed, n=1)
            hint = f"did you mean '{close[0]}'?" if close else f"allowed fields: {', '.join(allowed)}"
            raise self.error(f"unknown field '{name}'", f"remove it or rename it; {hint}", field=self.sub(name))

    def sub(self, key: str | int) -> str:
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else key

    def error(self, message: str, fix: str, field: str | None = None) -> SceneError:
        return self.error_type(message, source=self.source, field=field or self.path, fix=fix)

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def get(self, key: str, default=None):
        return self.data.get(key, default) if self.data.get(key) is not None else default

    def number(self, key: str, default=None, lo: float | None = None, hi: float | None = None,
               integer: bool = False):
        if not self.has(key):
            return default
        value = self.data[key]
        kind = "an integer" if integer else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
            raise self.error(f"must be {kind}, got {quote(value)}", f"write {kind}", field=self.sub(key))
        if not _finite(value):
            raise self.error(f"must be finite, got {quote(value)}", f"write {kind}", field=self.sub(key))
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            rng = f"between {lo} and {hi}" if lo is not None and hi is not None else (
                f">= {lo}" if lo is not None else f"<= {hi}")
            raise self.error(f"{quote(value)} is out of range", f"use a value {rng}", field=self.sub(key))
        return value

    def vector(self, key: str, n: int, default=None):
        if not self.has(key):
            return default
        value = self.data[key]
        if (not isinstance(value, (list, tuple)) or len(value) != n or
                not all(isinstance(v, (int, float)) and not isinstance(v, bool) and _finite(v) for v in value)):
            raise self.error(f"must be a list of {n} numbers, got {quote(value)}",
                             f"write [{', '.join(['0.0'] * n)}]", field=self.sub(key))
        return tuple(float(v) for v in value)

    def choice(self, key: str, options: tuple[str, ...], default=None):
        if not self.has(key):
            return default
        value = self.data[key]
        if not isinstance(value, str) or value not in options:
            close = difflib.get_close_matches(value, options, n=1) if isinstance(value, str) and len(value) < 80 else []
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise self.error(f"unknown value {quote(value)}{hint}", f"use one of: {', '.join(options)}",
                             field=self.sub(key))
        return value

    def string(self, key: str, default=None):
        if not self.has(key):
            return default
        value = self.data[key]
        if not isinstance(value, str) or not value:
            raise self.error(f"must be a non-empty string, got {quote(value)}", "write a text value",
                             field=self.sub(key))
        return value

    def boolean(self, key: str, default=False):
        if not self.has(key):
            return default
        value = self.data[key]
        if not isinstance(value, bool):
            raise self.error(f"must be true or false, got {quote(value)}", "write true or false", field=self.sub(key))
        return value

    def color(self, key: str, value=None):
        raw = self.data[key] if value is None else value
        try:
            return parse_color(raw)
        except ValueError as exc:
            raise self.error(str(exc), "write a colour name such as red, or [255, 0, 0]", field=self.sub(key)) from None


_Section = YamlSection


def _finite(value) -> bool:
    """A finite float, or an int a float can hold (``math.isfinite`` overflows on huge ints)."""
    if isinstance(value, int):
        return abs(value) < 1e300
    return math.isfinite(value)


def _field_names(cls) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls))


def _resolve_file(section: _Section, key: str, base: Path, what: str) -> str:
    raw = section.string(key)
    fix = (f"give a path to an existing {what} file (relative paths start at the scene's folder; "
           "'pybullet_data:NAME' reaches the files shipped with pybullet)")
    try:
        path = _file_path(raw, base)
        if path.is_dir():
            raise section.error(f"{quote(str(path), 400)} is a folder, not a {what} file", fix, field=section.sub(key))
        if not path.is_file():
            raise section.error(f"{what} file not found: {quote(str(path), 400)}", fix, field=section.sub(key))
        return str(path.resolve())
    except (OSError, RuntimeError, ValueError) as exc:   # a name too long, '~nobody/x', a NUL byte
        raise section.error(f"cannot use the path {quote(raw, 400)} ({exc.strerror if isinstance(exc, OSError) else exc})",
                            fix, field=section.sub(key)) from None


def _file_path(raw: str, base: Path) -> Path:
    """A file name of the scene as a path: relative to ``base``, or in pybullet's data folder."""
    if raw.startswith("pybullet_data:"):
        import pybullet_data

        return Path(pybullet_data.getDataPath()) / raw.split(":", 1)[1]
    path = Path(raw).expanduser()
    return path if path.is_absolute() else base / path


def _check_mesh(section: _Section, path: str) -> None:
    """Load the mesh as the simulator will (cached by content) and refuse one it cannot use."""
    from iosg_cli.errors import SimulationError
    from iosg_cli.sim.meshes import check_mesh

    try:
        check_mesh(path)
    except SimulationError as exc:
        text = exc.message
        text = f"mesh {path} {text[len('the mesh '):]}" if text.startswith("the mesh ") else f"mesh {path}: {text}"
        raise section.error(text, exc.fix or "", field=section.sub("mesh")) from None


def _texture(section: _Section, key: str, base: Path) -> TextureSpec | None:
    if not section.has(key):
        return None
    sec = _Section(section.data[key], section.sub(key), section.source, _field_names(TextureSpec))
    kind = sec.choice("kind", TEXTURE_KINDS, "checker")
    colors = TextureSpec.colors
    if sec.has("colors"):
        raw = sec.data["colors"]
        if not isinstance(raw, list) or len(raw) < 2:
            raise sec.error("must be a list of at least two colours", "write e.g. [red, white]", field=sec.sub("colors"))
        colors = tuple(sec.color("colors", c) for c in raw)
    path = _resolve_file(sec, "path", base, "texture image") if kind == "image" else None
    if kind == "image" and path is None:
        raise sec.error("texture kind 'image' needs a path", "add 'path: my_texture.png'", field=sec.sub("path"))
    return TextureSpec(kind=kind, colors=colors, scale=int(sec.number("scale", 8, lo=1, hi=64, integer=True)),
                       seed=int(sec.number("seed", 0, lo=0, hi=2**32 - 1, integer=True)), path=path)


def _object(raw: Any, index: int, source: str, base: Path, ws: Workspace) -> ObjectSpec:
    sec = _Section(raw, f"objects[{index}]", source, _field_names(ObjectSpec))
    kinds = [k for k in ("shape", "mesh", "urdf") if sec.has(k)]
    if len(kinds) != 1:
        raise sec.error("needs exactly one of 'shape', 'mesh' or 'urdf'" + (f", got {', '.join(kinds)}" if kinds else ""),
                        f"add 'shape: cube' (shapes: {', '.join(SHAPES)}), 'mesh: file.obj' or 'urdf: file.urdf'")
    spec = ObjectSpec(name=sec.string("name", f"object{index}"))
    if sec.has("shape"):
        spec.shape = sec.choice("shape", SHAPES)
    if sec.has("mesh"):
        spec.mesh = _resolve_file(sec, "mesh", base, "mesh")
    if sec.has("urdf"):
        spec.urdf = _resolve_file(sec, "urdf", base, "URDF")
    size = sec.vector("size", 3)
    if size is not None and min(size) <= 0:
        raise sec.error(f"sizes must be positive, got {list(size)}", "write [x, y, z] in metres, e.g. [0.04, 0.04, 0.04]",
                        field=sec.sub("size"))
    if size is not None and max(size) > 0.3:
        raise sec.error(f"size {list(size)} is over 0.3 m", "sizes are in metres: 4 cm is 0.04", field=sec.sub("size"))
    spec.size = size
    if sec.has("color"):
        spec.color = sec.color("color")
    spec.texture = _texture(sec, "texture", base)
    if not sec.has("position"):
        raise sec.error("missing 'position'", "add 'position: [x, y, z]' in metres (world frame, table at z = 0)")
    pos = sec.vector("position", 3)
    if not ws.contains_xy(pos[0], pos[1]):
        raise sec.error(f"position {list(pos)} is outside the workspace x {list(ws.x)}, y {list(ws.y)}",
                        "move the object inside the workspace (or widen 'workspace')", field=sec.sub("position"))
    if not (-0.01 <= pos[2] <= ws.z[1]):
        raise sec.error(f"height z = {pos[2]} is outside [0, {ws.z[1]}]",
                        "z is the height of the object's centre above the table, in metres", field=sec.sub("position"))
    spec.position = pos
    spec.orientation = sec.vector("orientation", 3, (0.0, 0.0, 0.0))
    quat = sec.vector("quaternion", 4)
    if quat is not None:
        norm = math.sqrt(sum(q * q for q in quat))
        if norm < 1e-6:
            raise sec.error("quaternion has zero length", "write [x, y, z, w], e.g. [0, 0, 0, 1]", field=sec.sub("quaternion"))
        spec.quaternion = tuple(q / norm for q in quat)
    spec.scale = float(sec.number("scale", 1.0, lo=1e-4, hi=100.0))
    if spec.mesh:
        _check_mesh(sec, spec.mesh)
    spec.target = sec.boolean("target", False)
    spec.mass = sec.number("mass", None, lo=1e-4, hi=10.0)
    spec.friction = sec.number("friction", None, lo=0.0, hi=5.0)
    spec.rest_on_table = sec.boolean("rest_on_table", False)
    return spec


def _generator(raw: Any, source: str) -> GeneratorSpec:
    sec = _Section(raw, "generator", source, _field_names(GeneratorSpec))
    gen = GeneratorSpec()
    gen.n_obstacles = int(sec.number("n_obstacles", gen.n_obstacles, lo=0, hi=60, integer=True))
    gen.n_targets = int(sec.number("n_targets", gen.n_targets, lo=1, hi=20, integer=True))
    for key in ("shapes", "target_colors", "obstacle_colors", "object_sets"):
        if sec.has(key):
            value = sec.data[key]
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise sec.error("must be a list of names", f"write e.g. {key}: [a, b]", field=sec.sub(key))
            if key == "shapes":
                bad = [v for v in value if v not in SHAPES]
                if bad:
                    raise sec.error(f"unknown shape {quote(bad[0])}", f"use shapes from: {', '.join(SHAPES)}", field=sec.sub(key))
            if key.endswith("colors"):
                for v in value:
                    sec.color(key, v)
            setattr(gen, key, tuple(value))
    region = sec.vector("region", 2)
    if region is not None:
        gen.region = region
    gen.drop_height = float(sec.number("drop_height", gen.drop_height, lo=0.0, hi=0.4))
    gen.size_jitter = float(sec.number("size_jitter", gen.size_jitter, lo=0.0, hi=0.5))
    gen.layout = sec.choice("layout", GENERATOR_LAYOUTS, gen.layout)
    return gen


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene YAML file."""
    path = Path(path)
    source = str(path)
    if path.is_dir():
        raise SceneError("is a folder, not a scene file", source=source,
                         fix="give a scene file; 'iosg scenes validate FOLDER' checks every scene in a folder")
    if not path.is_file():
        raise SceneError("scene file not found", source=source,
                         fix="check the path; 'iosg scenes list' shows the shipped scenes")
    return scene_from_dict(load_yaml_file(path), path)


def _check_camera(sec: _Section, camera: CameraSpec) -> None:
    """Refuse a camera without a viewing direction or with an empty depth range."""
    if math.dist(camera.eye, camera.target) < 1e-6:
        raise sec.error("'eye' and 'target' are the same point", "put the camera's eye away from the point it looks at",
                        field=sec.sub("target"))
    if not math.isfinite(math.dist(camera.eye, camera.target)) or max(map(abs, camera.eye + camera.target)) > 100:
        raise sec.error("'eye' or 'target' is more than 100 m away", "give eye and target in metres near the table",
                        field=sec.sub("eye"))
    if camera.near >= camera.far:
        raise sec.error(f"near {camera.near:g} is not below far {camera.far:g}", "write near < far (metres)",
                        field=sec.sub("far"))


def _description(top: _Section) -> str:
    """The scene's description: text (or left out)."""
    value = top.get("description", "")
    if not isinstance(value, str):
        raise top.error(f"must be text, got {quote(value)}",
                        "write 'description: some words' (quote it, e.g. \"...\", if it holds a colon or brackets)",
                        field="description")
    return value


def scene_from_dict(data: Any, path: Path | None = None) -> Scene:
    source = str(path) if path else "<scene>"
    base = path.parent if path else Path.cwd()
    top = _Section(data if data is not None else {}, "", source,
                   ("version", "name", "task", "description", "objects", "generator", "max_motions",
                    "workspace", "camera", "reference", "jitter"))
    version = top.number("version", 1, integer=True)
    if version != 1:
        raise top.error(f"unsupported scene version {version}", "this iosg reads version 1", field="version")
    scene = Scene(name=top.string("name", path.stem if path else "scene"), source=path)
    scene.task = top.choice("task", TASKS, "coordination")
    scene.description = _description(top)
    scene.max_motions = top.number("max_motions", None, lo=1, hi=200, integer=True)
    if top.has("workspace"):
        sec = _Section(top.data["workspace"], "workspace", source, _field_names(Workspace))
        ws = Workspace(x=sec.vector("x", 2, Workspace.x), y=sec.vector("y", 2, Workspace.y),
                       z=sec.vector("z", 2, Workspace.z),
                       resolution=float(sec.number("resolution", Workspace.resolution, lo=1e-4, hi=0.05)))
        for key in ("x", "y", "z"):
            lo, hi = getattr(ws, key)
            if hi <= lo:
                raise sec.error(f"range [{lo}, {hi}] is empty", "write [min, max] with min < max", field=sec.sub(key))
        scene.workspace = ws
    if top.has("camera"):
        sec = _Section(top.data["camera"], "camera", source, _field_names(CameraSpec))
        d = CameraSpec()
        scene.camera = CameraSpec(
            eye=sec.vector("eye", 3, d.eye), target=sec.vector("target", 3, d.target), up=sec.vector("up", 3, d.up),
            fov_deg=float(sec.number("fov_deg", d.fov_deg, lo=5, hi=120)),
            width=int(sec.number("width", d.width, lo=32, hi=4096, integer=True)),
            height=int(sec.number("height", d.height, lo=32, hi=4096, integer=True)),
            near=float(sec.number("near", d.near, lo=1e-3, hi=1.0)), far=float(sec.number("far", d.far, lo=0.1, hi=20)))
        _check_camera(sec, scene.camera)
        try:
            scene.camera.info()
        except ValueError as exc:
            raise sec.error(str(exc), "choose an 'up' vector that is not along eye -> target") from None
    if top.has("reference"):
        sec = _Section(top.data["reference"], "reference", source, _field_names(ReferenceSpec))
        ref = ReferenceSpec(mode=sec.choice("mode", ("render", "image"), "render"))
        if ref.mode == "image":
            if not sec.has("image"):
                raise sec.error("mode 'image' needs an image file", "add 'image: reference.png'", field=sec.sub("image"))
            ref.image = _resolve_file(sec, "image", base, "reference image")
        ref.yaw = sec.number("yaw", None)
        ref.size = int(sec.number("size", ref.size, lo=16, hi=1024, integer=True))
        scene.reference = ref
    if top.has("jitter"):
        sec = _Section(top.data["jitter"], "jitter", source, _field_names(JitterSpec))
        scene.jitter = JitterSpec(position=float(sec.number("position", 0.002, lo=0.0, hi=0.05)),
                                  yaw=float(sec.number("yaw", 0.02, lo=0.0, hi=math.pi)))
    if top.has("generator"):
        scene.generator = _generator(top.data["generator"], source)
    raw_objects = top.get("objects", [])
    if not isinstance(raw_objects, list):
        raise top.error("must be a list of objects", "write each object as '- name: ...'", field="objects")
    scene.objects = [_object(o, k, source, base, scene.workspace) for k, o in enumerate(raw_objects)]
    targets = [k for k, o in enumerate(scene.objects) if o.target]
    if len(targets) > 1:
        raise top.error(f"{len(targets)} objects are marked as target (objects {targets})",
                        "mark exactly one object with 'target: true'", field=f"objects[{targets[1]}].target")
    if not scene.objects and scene.generator is None:
        raise top.error("the scene has no objects and no generator",
                        "add an 'objects' list or a 'generator' section", field="objects")
    if scene.objects and not targets and scene.generator is None:
        raise top.error("no object is marked as target", "add 'target: true' to the object to find and grasp",
                        field="objects")
    counts = Counter(o.name for o in scene.objects)
    dup = next((n for n, c in counts.items() if c > 1), None)
    if dup:
        raise top.error(f"object name {quote(dup)} is used twice", "give every object its own name", field="objects")
    return scene


def _clean(value):
    import numpy as np

    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, tuple):
        return [_clean(v) for v in value]
    if isinstance(value, list):
        return [_clean(v) for v in value]
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, float):
        return round(value, 6)
    return value


def color_to_yaml(color) -> str | list[int]:
    """A palette name when the colour is one, else [r, g, b] in 0-255."""
    from iosg_cli.scene.colors import PALETTE

    rgb = tuple(int(round(float(c) * 255)) for c in color)
    for name, value in PALETTE.items():
        if value == rgb and name != "gray":
            return name
    return list(rgb)


def scene_to_dict(scene: Scene) -> dict:
    """A scene as the YAML mapping ``scene_from_dict`` reads (defaults left out)."""
    out: dict[str, Any] = {"version": 1, "name": scene.name, "task": scene.task}
    if scene.description:
        out["description"] = scene.description
    if scene.max_motions is not None:
        out["max_motions"] = scene.max_motions
    if scene.workspace != Workspace():
        out["workspace"] = _clean(asdict(scene.workspace))
    if scene.camera != CameraSpec():
        out["camera"] = _clean(asdict(scene.camera))
    if scene.reference != ReferenceSpec():
        out["reference"] = {k: v for k, v in _clean(asdict(scene.reference)).items() if v is not None}
    if scene.jitter != JitterSpec():
        out["jitter"] = _clean(asdict(scene.jitter))
    if scene.generator is not None:
        out["generator"] = _clean(asdict(scene.generator))
    objects = []
    default = ObjectSpec(name="")
    for obj in scene.objects:
        item: dict[str, Any] = {"name": obj.name}
        for f in fields(ObjectSpec):
            if f.name == "name":
                continue
            value = getattr(obj, f.name)
            if value is None or value == getattr(default, f.name):
                continue
            if f.name == "texture":
                value = {k: v for k, v in asdict(value).items() if v is not None}
                value["colors"] = [color_to_yaml(c) for c in value["colors"]]
            if f.name == "color":
                value = color_to_yaml(value)
            item[f.name] = _clean(value)
        if "position" not in item:
            item["position"] = _clean(obj.position)
        objects.append(item)
    out["objects"] = objects
    return out


def dump_scene(scene: Scene) -> str:
    return yaml.safe_dump(scene_to_dict(scene), sort_keys=False, default_flow_style=None)


def find_scene_files(patterns: list[str]) -> list[Path]:
    """Expand files, folders (recursively) and globs to scene files, in a stable order."""
    found: list[Path] = []
    for pattern in patterns:
        path = Path(pattern)
        if path.is_dir():
            found.extend(sorted(p for p in path.rglob("*") if p.suffix in SCENE_SUFFIXES))
        elif path.is_file():
            found.append(path)
        else:
            matches = sorted(Path(m) for m in glob.glob(pattern, recursive=True))
            matches = [m for m in matches if m.is_file() and m.suffix in SCENE_SUFFIXES]
            if not matches:
                raise SceneError("no scene file matches", source=pattern,
                                 fix="give scene files, folders of scenes or globs such as 'scenes/coordination/*.yaml'")
            found.extend(matches)
    seen, unique = set(), []
    for p in found:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique
