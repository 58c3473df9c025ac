"""``zoo/registry.yaml``: one entry per checkpoint, schema-validated with file, field and fix."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from iosg_cli.errors import IosgError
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


def load_registry(path: str | Path | None = None) -> dict[str, ZooEntry]:
    path = Path(path) if path else registry_path()
    if not path.is_file():
        raise IosgError("zoo registry not found", source=str(path),
                        fix="set IOSG_ZOO_REGISTRY to a registry.yaml or reinstall iosg")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise _err(path, None, f"not valid YAML: {exc}", "fix the YAML syntax") from None
    if not isinstance(data, dict) or not isinstance(data.get("models"), list):
        raise _err(path, "models", "the registry needs a 'models' list", "write 'models:' followed by '- name: ...' entries")
    entries: dict[str, ZooEntry] = {}
    for k, raw in enumerate(data["models"]):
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
            raise _err(path, f"{where}.name", f"bad name {name!r}", "use lower-case letters, digits, '.', '_' and '-'")
        if name in entries:
            raise _err(path, f"{where}.name", f"name {name!r} is used twice", "give every entry its own name")
        if raw["kind"] not in KINDS:
            raise _err(path, f"{where}.kind", f"unknown kind {raw['kind']!r}", f"use one of: {', '.join(KINDS)}")
        files = []
        for j, f in enumerate(raw["files"]):
            fw = f"{where}.files[{j}]"
            if not isinstance(f, dict) or set(f) != {"path", "sha256"}:
                raise _err(path, fw, "each file needs exactly 'path' and 'sha256'", "write {path: model.safetensors, sha256: ...}")
            if not SHA256.match(str(f["sha256"])):
                raise _err(path, f"{fw}.sha256", f"not a sha256 hex digest: {f['sha256']!r}",
                           "write the 64 lower-case hex digits of 'sha256sum FILE'")
            rel = str(f["path"])
            if not rel or rel.startswith("/") or "\\" in rel or any(p in ("", ".", "..") for p in rel.split("/")):
                raise _err(path, f"{fw}.path", f"bad file path {rel!r}",
                           "give a path inside the checkpoint folder, such as model.safetensors or dqn/config.json")
            if Path(f["path"]).suffix in (".bin", ".pt", ".pth", ".pkl", ".ckpt"):
                raise _err(path, f"{fw}.path", "pickle files are not allowed in the zoo",
                           "ship model.safetensors beside config.json")
            files.append(ZooFile(str(f["path"]), str(f["sha256"])))
        prefix = "dqn/" if raw["kind"] == "bundle" else ""      # a bundle: dqn/ (+ coordinator folders), no top level
        needed = {f"{prefix}config.json", f"{prefix}model.safetensors"}
        if not needed <= {f.path for f in files}:
            what = "a bundle needs dqn/config.json and dqn/model.safetensors" if prefix else \
                "a checkpoint needs config.json and model.safetensors"
            raise _err(path, f"{where}.files", what, "list both files with their sha256")
        hub = None
        if raw.get("hub") is not None:
            h = raw["hub"]
            if not isinstance(h, dict) or "repo_id" not in h or not set(h) <= {"repo_id", "revision", "subfolder"}:
                raise _err(path, f"{where}.hub", "hub needs 'repo_id' (and optional 'revision', 'subfolder')",
                           "write {repo_id: org/name, revision: main}")
            hub = HubSource(str(h["repo_id"]), str(h.get("revision", "main")), str(h.get("subfolder", "") or ""))
        shipped = None
        if raw.get("shipped") is not None:
            shipped = (path.parent / str(raw["shipped"])).resolve()
            if not shipped.is_dir():
                raise _err(path, f"{where}.shipped", f"shipped folder not found: {shipped}",
                           "point 'shipped' at a folder beside the registry, or remove it")
        if hub is None and shipped is None:
            raise _err(path, where, "the entry says neither where it is shipped nor where it lives on the hub",
                       "add 'shipped: FOLDER' and/or 'hub: {repo_id: ..., revision: ...}'")
        metrics = raw.get("metrics") or {}
        if not isinstance(metrics, dict):
            raise _err(path, f"{where}.metrics", "metrics must be a mapping", "write 'metrics: {name: value}'")
        entries[name] = ZooEntry(name, raw["kind"], str(raw["description"]), files, str(raw["license"]),
                                 str(raw["command"]), metrics, hub, shipped)
    return entries


def get_entry(name: str, path: str | Path | None = None) -> ZooEntry:
    import difflib

    entries = load_registry(path)
    if name not in entries:
        close = difflib.get_close_matches(name, list(entries), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise IosgError(f"no zoo entry named {name!r}{hint}", source=str(path or registry_path()),
                        fix=f"use one of: {', '.join(sorted(entries))} ('iosg zoo list')")
    return entries[name]
