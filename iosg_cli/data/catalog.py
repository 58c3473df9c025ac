"""Objects for the matching dataset and their split (by object, never by image).

Known families (blocks in the eight block colours and five more, blocks with
procedural and image textures, pybullet_data random_urdfs 000-149 as they come
200-349 with random patch textures and 350-499 light with small dark prints)
are divided 70 / 10 / 20 into
train / val / test by a stable hash of the object id. The novel split is the
same procedural shape generator with another texture kind (random_urdfs
500-579 by default, with procedural noise textures), plus pybullet_data toys
and the mug. Objects given with ``--objects`` form a split of their own.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path

from iosg_cli.errors import IosgError
from iosg_cli.scene.colors import BLOCK_COLORS, parse_color
from iosg_cli.scene.schema import ObjectSpec
from iosg_cli.sim.shapes import SHAPES
from iosg_cli.sim.textures import TextureSpec

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".dae", ".off", ".glb")
TEXTURE_PAIRS = (("red", "white"), ("blue", "yellow"), ("green", "black"), ("orange", "blue"))
EXTRA_COLORS = ("white", "black", "brown", "pink", "cyan")
IMAGE_TEXTURES = ("checker_blue.png", "tex256.png", "uvmap.png", "colors16.png", "checker_grid.jpg")
PALETTE_NAMES = ("red", "orange", "yellow", "green", "blue", "indigo", "violet", "white", "black", "brown", "pink",
                 "cyan", "block")


@dataclass(frozen=True)
class CatalogObject:
    id: str
    family: str
    split: str
    spec: ObjectSpec


def known_split(object_id: str) -> str:
    bucket = int(hashlib.sha1(object_id.encode()).hexdigest()[:8], 16) % 10
    return "train" if bucket < 7 else ("val" if bucket == 7 else "test")


def _pybullet_data() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath())


def builtin_catalog(n_random_urdfs: int = 150, n_novel: int = 80, n_patches: int = 150) -> list[CatalogObject]:
    import numpy as np

    out: list[CatalogObject] = []

    def known(oid, family, spec):
        out.append(CatalogObject(oid, family, known_split(oid), spec))

    root = _pybullet_data()
    for shape in SHAPES:
        for color in BLOCK_COLORS:
            known(f"block-{shape}-{color}", "blocks", ObjectSpec(name=shape, shape=shape, color=parse_color(color)))
        for color in EXTRA_COLORS:
            known(f"block-{shape}-{color}", "blocks-extra", ObjectSpec(name=shape, shape=shape, color=parse_color(color)))
        for image in IMAGE_TEXTURES:
            if (root / image).exists():
                tex = TextureSpec(kind="image", path=str(root / image))
                known(f"image-textured-{shape}-{Path(image).stem}", "image-textured-blocks",
                      ObjectSpec(name=shape, shape=shape, texture=tex))
        for kind in ("checker", "stripes"):
            for a, b in TEXTURE_PAIRS:
                tex = TextureSpec(kind=kind, colors=(parse_color(a), parse_color(b)), scale=6)
                known(f"textured-{shape}-{kind}-{a}-{b}", "textured-blocks", ObjectSpec(name=shape, shape=shape, texture=tex))
    for k in range(n_random_urdfs):
        path = root / "random_urdfs" / f"{k:03d}" / f"{k:03d}.urdf"
        if path.exists():
            known(f"random-urdf-{k:03d}", "random_urdfs", ObjectSpec(name=path.stem, urdf=str(path)))
    rng = np.random.default_rng(7)
    for k in range(200, 200 + n_patches):
        path = root / "random_urdfs" / f"{k:03d}" / f"{k:03d}.urdf"
        if path.exists():
            names = rng.choice(PALETTE_NAMES, size=3, replace=False)
            tex = TextureSpec(kind="patches", colors=tuple(parse_color(str(n)) for n in names), scale=6, seed=k)
            known(f"patched-urdf-{k:03d}", "random_urdfs-patches", ObjectSpec(name=path.stem, urdf=str(path), texture=tex))
    # light objects told apart by small dark prints (labels, seams, studs): white, cream and grey bases
    for k in range(350, 350 + n_patches):
        path = root / "random_urdfs" / f"{k:03d}" / f"{k:03d}.urdf"
        if path.exists():
            base = ("white", "block", "pink", "yellow")[k % 4]
            marks = rng.choice(["black", "red", "blue", "green", "brown", "indigo"], size=2, replace=False)
            tex = TextureSpec(kind="patches", colors=(parse_color(base), parse_color(base), parse_color(base),
                                                      *(parse_color(str(n)) for n in marks)), scale=5, seed=k)
            known(f"printed-urdf-{k:03d}", "random_urdfs-printed", ObjectSpec(name=path.stem, urdf=str(path), texture=tex))
    for k in range(500, 500 + n_novel):
        path = root / "random_urdfs" / f"{k:03d}" / f"{k:03d}.urdf"
        if path.exists():
            a, b = TEXTURE_PAIRS[k % len(TEXTURE_PAIRS)]
            tex = TextureSpec(kind="noise", colors=(parse_color(a), parse_color(b)), scale=4, seed=k)
            out.append(CatalogObject(f"novel-urdf-{k:03d}", "random_urdfs-noise", "novel",
                                     ObjectSpec(name=path.stem, urdf=str(path), texture=tex)))
    for path in sorted((root / "toys").glob("*.urdf")) + [root / "objects" / "mug.urdf"]:
        out.append(CatalogObject(f"pybullet-{path.stem}", "pybullet-objects", "novel",
                                 ObjectSpec(name=path.stem, urdf=str(path))))
    return out


def user_catalog(folder: str | Path, split: str | None = None) -> list[CatalogObject]:
    """A folder with one sub-folder per object holding a .urdf, or a folder of mesh files (one per object)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise IosgError("object folder not found", source=str(folder),
                        fix="give a folder with one sub-folder per object (holding a .urdf) or a folder of mesh files")
    split = split or folder.name
    out = []
    for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
        urdfs = sorted(sub.glob("*.urdf"))
        if urdfs:
            out.append(CatalogObject(f"{split}-{sub.name}", f"user:{folder.name}", split,
                                     ObjectSpec(name=sub.name, urdf=str(urdfs[0]))))
    for mesh in sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES):
        out.append(CatalogObject(f"{split}-{mesh.stem}", f"user:{folder.name}", split,
                                 ObjectSpec(name=mesh.stem, mesh=str(mesh))))
    if not out:
        raise IosgError("no objects found", source=str(folder),
                        fix="put one sub-folder per object with a .urdf inside, or mesh files (.obj, .stl, .ply)")
    return out


def placed(obj: CatalogObject, position, yaw: float, tilt: tuple[float, float] = (0.0, 0.0)) -> ObjectSpec:
    return replace(obj.spec, position=tuple(position), orientation=(tilt[0], tilt[1], yaw), target=False)
