"""``zoo/registry.yaml``: one entry per checkpoint, schema-validated with file, field and fix."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path


from iosg_cli.errors import IosgError
from iosg_cli.scene.quote import quote
from iosg_cli.fileio import is_within
from iosg_cli.paths import shipped_dir

KINDS = ("tsn", "dqn", "coordinator", "high-level", "bundle")
ENTRY_FIELDS = ("name", "kind", "description", "files", "hub", "shipped", "license", "command", "metrics")
SHA256 = re.compile(r"^[0-9a-f]{64}$")


@dataclass(frozen=True)
class ZooFile:
    path: str
    sha256: str


@dataclass(frozen=True)
class HubSource:
    repo_id: str
    revision: str = "main"
    subfolder: str = ""


@dataclass
class ZooEntry:
    name: str
    kind: str
    description: str
    files: list[ZooFile]
    license: str
    command: str
    metrics: dict = field(default_factory=dict)
    hub: HubSource | None = None
    shipped: Path | None = None      # absolute folder, when the checkpoint ships with iosg


def zoo_root() -> Path:
    """zoo/ of a source checkout, else the copy installed as ``iosg_cli.shipped_zoo``."""
    return shipped_dir("zoo", "shipped_zoo", "registry.yaml")


def registry_path() -> Path:
    """``$IOSG_ZOO_REGISTRY`` if set, else the shipped ``zoo/registry.yaml``."""
    env = os.environ.get("IOSG_ZOO_REGISTRY")
    return Path(env) if env else zoo_root() / "registry.yaml"


def _err(source, field_, message, fix):
    return IosgError(message, source=str(source), field=field_, fix=fix)


def _read_registry(path: Path):
    """The registry's YAML data; a missing, unreadable, non-UTF-8 or invalid file is a clear error."""
    if not path.is_file():
        via = " (named by IOSG_ZOO_REGISTRY)" if os.environ.get("IOSG_ZOO_REGISTRY") else ""
        raise IosgError(f"zoo registry not found{via}", source=str(path),
                        fix="set IOSG_ZOO_REGISTRY to a registry.yaml or reinstall iosg")
    from iosg_cli.scene.safe_yaml import load_yaml_file

    return load_yaml_file(path, "registry", error=IosgError)   # bounded: size, nesting, aliases, UTF-8


def _bad_relative_path(rel) -> bool:
    """True unless ``rel`` is a plain relative path that stays inside its folder (no '..', '.', '/' or '\\')."""
    return (not isinstance(rel, str) or not rel or rel.startswith("/") or "\\" in rel or ":" in rel.split("/")[0]
            or any(p in ("", ".", "..") for p in rel.split("/")))


def _files(path: Path, where: str, raw) -> list[ZooFile]:
    """The entry's ``files`` list, each a relative path inside the checkpoint folder and a sha256."""
    if not isinstance(raw, list):
        raise _err(path, f"{where}.files", f"files must be a list, got {type(raw).__name__} {quote(raw)}",
                   "write 'files:' followed by '- {path: model.safetensors, sha256: ...}' lines")
    files = []
    for j, f in enumerate(raw):
        fw = f"{where}.files[{j}]"
        if not isinstance(f, dict) or set(f) != {"path", "sha256"}:
            raise _err(path, fw, "each file needs exactly 'path' and 'sha256'", "write {path: model.safetensors, sha256: ...}")
        if not SHA256.match(str(f["sha256"])):
            raise _err(path, f"{fw}.sha256", f"not a sha256 hex digest: {quote(f['sha256'])}",
                       "write the 64 lower-case hex digits of 'sha256sum FILE' (in quotes)")
        if _bad_relative_path(f["path"]):
            raise _err(path, f"{fw}.path", f"bad file path {quote(f['path'])}: it must stay inside the entry's folder",
                       "give a relative path inside the checkpoint folder, without '..', such as model.safetensors "
                       "or dqn/config.json")
        if Path(f["path"]).suffix in (".bin", ".pt", ".pth", ".pkl", ".ckpt"):
            raise _err(path, f"{fw}.path", "pickle files are not allowed in the zoo",
                       "ship model.safetensors beside config.json")
        files.append(ZooFile(f["path"], str(f["sha256"])))
    return files


def _check_needed(path: Path, where: str, kind: str, files: list[ZooFile]) -> None:
    prefix = "dqn/" if kind == "bundle" else ""      # a bundle: dqn/ (+ coordinator folders), no top level
    if not {f"{prefix}config.json", f"{prefix}model.safetensors"} <= {f.path for f in files}:
        what = "a bundle needs dqn/config.json and dqn/model.safetensors" if prefix else \
            "a checkpoint needs config.json and model.safetensors"
        raise _err(path, f"{where}.files", what, "list both files with their sha256")


def _hub(path: Path, where: str, h) -> HubSource | None:
    if h is None:
        return None
    if not isinstance(h, dict) or "repo_id" not in h or not set(h) <= {"repo_id", "revision", "subfolder"}:
        raise _err(path, f"{where}.hub", "hub needs 'repo_id' (and optional 'revision', 'subfolder')",
                   "write {repo_id: org/name, revision: main}")
    subfolder = h.get("subfolder") or ""
    if subfolder and _bad_relative_path(str(subfolder).strip("/")):
        raise _err(path, f"{where}.hub.subfolder", f"bad subfolder {quote(subfolder)}: it must stay inside the repo",
                   "give a folder of the hub repo, without '..', such as tsn or models/tsn")
    repo_id = h["repo_id"]
    if not isinstance(repo_id, str) or not re.fullmatch(r"[A-Za-z0-9][\w.-]{0,95}(/[\w.-]{1,96})?", repo_id) \
            or ".." in repo_id:
        raise _err(path, f"{where}.hub.repo_id", f"bad repo_id {quote(repo_id)}",
                   "write the hub repository as org/name (letters, digits, '-', '_', '.')")
    revision = h.get("revision", "main")
    if not isinstance(revision, str) or not revision or any(c.isspace() for c in revision) or len(revision) > 200:
        raise _err(path, f"{where}.hub.revision", f"bad revision {quote(revision)}",
                   "write a branch, tag or commit, such as main")
    return HubSource(repo_id, revision, str(subfolder))


def _shipped(path: Path, where: str, raw, files: list[ZooFile]) -> Path | None:
    """The entry's shipped folder (beside the registry); a file in it may not lead outside it (a link)."""
    if raw is None:
        return None
    if not isinstance(raw, str) or not raw or "\0" in raw or len(raw) > 200 or _bad_relative_path(raw.strip("/")):
        raise _err(path, f"{where}.shipped", f"bad shipped folder {quote(raw)}",
                   "name a folder beside the registry, such as tsn-default")
    shipped = (path.parent / raw).resolve()
    if not shipped.is_dir():
        raise _err(path, f"{where}.shipped", f"shipped folder not found: {shipped}",
                   "point 'shipped' at a folder beside the registry, or remove it")
    for j, f in enumerate(files):
        target = (shipped / f.path).resolve()
        if not is_within(target, shipped):
            raise _err(path, f"{where}.files[{j}].path", f"{shipped / f.path} leads outside the entry's folder "
                       f"(to {target})", f"put the file itself in {shipped}, not a link to it")
    return shipped


def _entry(path: Path, k: int, raw, entries: dict) -> ZooEntry:
    """One checked ``models[k]`` entry."""
    where = f"models[{k}]"
    if not isinstance(raw, dict):
        raise _err(path, where, "each entry must be a mapping", "write 'name: ...', 'kind: ...' lines")
    unknown = [key for key in raw if key not in ENTRY_FIELDS]
    if unknown:
        raise _err(path, f"{where}.{unknown[0]}", f"unknown field '{unknown[0]}'",
                   f"allowed fields: {', '.join(ENTRY_FIELDS)}")
    for key in ("name", "kind", "description", "files", "license", "command"):
        if key not in raw or raw[key] in (None, "", []):
            raise _err(path, f"{where}.{key}", f"missing '{key}'", f"add '{key}:' to the entry")
    name = str(raw["name"])
    if not re.match(r"^[a-z0-9][a-z0-9._-]*$", name):
        raise _err(path, f"{where}.name", f"bad name {quote(name)}", "use lower-case letters, digits, '.', '_' and '-'")
    if name in entries:
        raise _err(path, f"{where}.name", f"name {quote(name)} is used twice", "give every entry its own name")
    if not isinstance(raw["kind"], str) or raw["kind"] not in KINDS:
        raise _err(path, f"{where}.kind", f"unknown kind {quote(raw['kind'])}", f"use one of: {', '.join(KINDS)}")
    files = _files(path, where, raw["files"])
    _check_needed(path, where, raw["kind"], files)
    hub = _hub(path, where, raw.get("hub"))
    shipped = _shipped(path, where, raw.get("shipped"), files)
    if hub is None and shipped is None:
        raise _err(path, where, "the entry says neither where it is shipped nor where it lives on the hub",
                   "add 'shipped: FOLDER' and/or 'hub: {repo_id: ..., revision: ...}'")
    metrics = raw.get("metrics") or {}
    if not isinstance(metrics, dict):
        raise _err(path, f"{where}.metrics", "metrics must be a mapping", "write 'metrics: {name: value}'")
    return ZooEntry(name, raw["kind"], str(raw["description"]), files, str(raw["license"]), str(raw["command"]),
                    metrics, hub, shipped)


def load_registry(path: str | Path | None = None) -> dict[str, ZooEntry]:
    """Every entry of the registry, checked: an error names the file, the entry's field and the fix."""
    path = Path(path) if path else registry_path()
    data = _read_registry(path)
    if not isinstance(data, dict) or not isinstance(data.get("models"), list):
        raise _err(path, "models", "the registry needs a 'models' list", "write 'models:' followed by '- name: ...' entries")
    entries: dict[str, ZooEntry] = {}
    for k, raw in enumerate(data["models"]):
        entry = _entry(path, k, raw, entries)
        entries[entry.name] = entry
    return entries


def get_entry(name: str, path: str | Path | None = None) -> ZooEntry:
    import difflib

    entries = load_registry(path)
    if name not in entries:
        close = difflib.get_close_matches(name, list(entries), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise IosgError(f"no zoo entry named {quote(name)}{hint}", source=str(path or registry_path()),
                        fix=f"use one of: {', '.join(sorted(entries))} ('iosg zoo list')")
    return entries[name]
