"""The files an evaluation reads, listed before it starts so that its outputs never replace one of them."""

from __future__ import annotations

from pathlib import Path


def model_inputs(spec: str | Path) -> list[Path]:
    """A model's folder and files as they are found here: a local path, or ``zoo:NAME`` (the registry and the
    shipped or cached copy). Nothing is downloaded; an unknown zoo name is an error."""
    from iosg_cli.zoo.resolve import ZOO_PREFIX

    text = str(spec)
    if text.startswith(ZOO_PREFIX):
        from iosg_cli.zoo.registry import get_entry, registry_path
        from iosg_cli.zoo.resolve import cached_files, shipped_files

        entry = get_entry(text[len(ZOO_PREFIX):])
        files = list((shipped_files(entry) or cached_files(entry) or {}).values())
        return [registry_path(), *sorted({p.parent for p in files}), *files]
    folder = Path(text)
    return [folder, *sorted(p for p in folder.rglob("*") if p.is_file())] if folder.is_dir() else [folder]


def dataset_inputs(data: str | Path) -> list[Path]:
    """A dataset folder, its index and the object files the index names."""
    from iosg_cli.data.dataset import load_index

    data = Path(data)
    inputs = [data, data / "index.json"]
    try:
        inputs += [data / e["file"] for e in load_index(data).get("objects", []) if e.get("file")]
    except Exception:          # an unreadable index is reported by the evaluation itself
        pass
    return inputs


def tsn_eval_inputs(data: str | Path, models: list) -> list[Path]:
    """Every file ``eval-tsn`` reads: the dataset's and each model's (the default model when none is named)."""
    from iosg_cli.models.checkpoint import default_model

    inputs = dataset_inputs(data)
    for name in list(models) or [default_model("tsn")]:
        inputs += model_inputs(name)
    return inputs


def similarity_model_inputs(similarity: str | None, model: str | None) -> list[Path]:
    """The checkpoint files a similarity backend reads: ``model``'s, or the default model's for the built-in TSN."""
    if model:
        return model_inputs(model)
    if similarity:
        from iosg_cli.models.checkpoint import default_model
        from iosg_cli.perception import SIMILARITY
        from iosg_cli.perception.similarity import TSNSimilarity

        if SIMILARITY.get(similarity) is TSNSimilarity:
            return model_inputs(default_model("tsn"))
    return []


def object_files(spec) -> list[Path]:
    """The files an object spec names: the folders of its URDF and mesh (their meshes and textures lie
    beside them) and its texture image."""
    files = [Path(p).resolve().parent for p in (spec.urdf, spec.mesh) if p]
    if spec.texture is not None and spec.texture.path:
        files.append(Path(spec.texture.path).resolve())
    return files


def scene_inputs(scene_file: str | Path) -> list[Path]:
    """A scene file and every file it names: its objects' files (``object_files``) and the reference
    image. Generated objects from ``object_sets`` outside pybullet_data are named as they are written
    (relative to the working folder)."""
    from iosg_cli.scene.loader import load_scene

    scene = load_scene(scene_file)
    files = [Path(scene_file).resolve()]
    for spec in scene.objects:
        files += object_files(spec)
    if scene.reference.image:
        files.append(Path(scene.reference.image).resolve())
    if scene.generator is not None:
        files += [Path(e).resolve() for e in scene.generator.object_sets if not e.startswith("pybullet_data:")]
    return files
