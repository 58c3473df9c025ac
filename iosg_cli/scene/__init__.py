"""Scenes: the YAML format, its validation, random generators and the GTI importer."""

from iosg_cli.scene.schema import ObjectSpec, ReferenceSpec, Scene, GeneratorSpec, JitterSpec, TASKS  # noqa: F401
from iosg_cli.scene.loader import load_scene, scene_to_dict, find_scene_files, dump_scene  # noqa: F401
