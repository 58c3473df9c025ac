"""Objects for the matching dataset and their split (by object, never by image).

Known families (blocks in the eight block colours and five more, blocks with
procedural and image textures, pybullet_data random_urdfs 000-149 as they come
200-349 with random patch textures and 350-499 light with small dark prints)
are divided 70 / 10 / 20 into
train / val / test by a stable hash of the object id. The novel split is the
same procedural shape generator with another texture kind (random_urdfs
500-579 by default, with procedural noise textures), plus pybullet_data toys
and the mug. Objects given with ``--objects`` form a split of their own.

Scanned household objects (a YCB-layout folder, ``--ycb``) form the family
``ycb``, split by object into exact counts (``scanned_splits``), and their
plain twins ``ycb-plain`` (the same meshes painted one grey): training and
validation twins join those splits, the test objects' twins form the split
``untextured`` (where only shape tells objects apart). Objects of these
families are rendered in clutter of their own family (``group``).

Every URDF object is scaled down, if needed, so its largest side is at most
``MAX_EXTENT`` (the workspace is 0.448 m square, the views are cropped from
its middle): scanned objects come at their real size.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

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


MAX_EXTENT = 0.20            # metres: largest side of a catalogue object once scaled
PLAIN_COLOR = "block"        # the colour untextured twins are painted (GTI's grey)
SCANNED_TEST, SCANNED_VAL = 0.3, 0.12   # fractions of a scanned family held out for test and validation


@dataclass(frozen=True)
class CatalogObject:
    id: str
    family: str
    split: str
    spec: ObjectSpec
    group: str | None = None     # clutter pool: neighbours come from objects of the same group (default: split)

    @property
    def clutter_group(self) -> str:
        return self.group or self.split


def source_of(family: str, sources) -> bool:
    """Whether ``family`` belongs to one of ``sources`` (a family name, or its prefix before '-' or ':')."""
    return any(family == s or family.startswith(f"{s}-") or family.startswith(f"{s}:") for s in sources)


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


def urdf_extents(urdfs: list[Path]) -> list[float]:
    """Largest side (m) of each URDF's axis-aligned box as loaded, at scale 1 (one pybullet client for all)."""
    from iosg_cli.sim.client import direct_client

    client = direct_client()
    out = []
    try:
        for urdf in urdfs:
            try:
                body = client.loadURDF(str(urdf))
            except Exception as exc:   # pybullet raises a bare error
                raise IosgError(f"pybullet could not load the URDF ({exc})", source=str(urdf),
                                fix="check the URDF and the mesh files it names") from None
            boxes = [client.getAABB(body, link) for link in range(-1, client.getNumJoints(body))]
            lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
            out.append(float((hi - lo).max()))
            client.removeBody(body)
    finally:
        client.disconnect()
    return out


def urdf_extent(urdf: str | Path) -> float:
    """Largest side (m) of one URDF's axis-aligned box as loaded, at scale 1."""
    return urdf_extents([Path(urdf)])[0]


def fit_scale(extent: float, limit: float = MAX_EXTENT) -> float:
    """Scale (<= 1) that brings an object's largest side to at most ``limit``."""
    return 1.0 if extent <= limit else round(limit / extent, 4)


def _object_folders(folder: Path) -> list[tuple[str, Path]]:
    """(name, first .urdf) of every sub-folder holding one, by name."""
    found = ((sub.name, sorted(sub.glob("*.urdf"))) for sub in sorted(p for p in folder.iterdir() if p.is_dir()))
    return [(name, urdfs[0]) for name, urdfs in found if urdfs]


def _plain(spec: ObjectSpec) -> ObjectSpec:
    return replace(spec, color=parse_color(PLAIN_COLOR), texture=None)


def _urdf_specs(found: list[tuple[str, Path]]) -> list[ObjectSpec]:
    """One spec per (name, urdf), scaled to fit ``MAX_EXTENT``."""
    extents = urdf_extents([urdf for _, urdf in found])
    return [ObjectSpec(name=name, urdf=str(urdf), scale=fit_scale(e)) for (name, urdf), e in zip(found, extents)]


def _require_folder(folder: Path) -> None:
    if not folder.is_dir():
        raise IosgError("object folder not found", source=str(folder),
                        fix="give a folder with one sub-folder per object (holding a .urdf) or a folder of mesh files")


def scanned_splits(names: list[str]) -> dict[str, str]:
    """Split a scanned family by object into exact counts: 30 % test, 12 % val, the rest train (stable order)."""
    order = sorted(names, key=lambda n: hashlib.sha1(n.encode()).hexdigest())
    n_test, n_val = round(SCANNED_TEST * len(order)), round(SCANNED_VAL * len(order))
    return {n: "test" if k < n_test else "val" if k < n_test + n_val else "train" for k, n in enumerate(order)}


def scanned_catalog(folder: str | Path, family: str = "ycb") -> list[CatalogObject]:
    """A YCB-layout folder (one sub-folder per object with a .urdf) as a known family and its plain twins."""
    folder = Path(folder)
    _require_folder(folder)
    found = _object_folders(folder)
    if len(found) < 5:
        raise IosgError(f"a scanned family needs at least 5 objects, the folder has {len(found)}", source=str(folder),
                        fix="give a folder with one sub-folder per object, each holding a .urdf")
    splits = scanned_splits([name for name, _ in found])
    out = []
    for spec in _urdf_specs(found):
        name, split = spec.name, splits[spec.name]
        out.append(CatalogObject(f"{family}-{name}", family, split, spec, group=f"{split}/{family}"))
        plain_split = "untextured" if split == "test" else split
        out.append(CatalogObject(f"{family}-plain-{name}", f"{family}-plain", plain_split, _plain(spec),
                                 group=f"{plain_split}/{family}-plain"))
    return out


def user_catalog(folder: str | Path, split: str | None = None, untextured: bool = False) -> list[CatalogObject]:
    """A folder with one sub-folder per object holding a .urdf, or a folder of mesh files (one per object).

    With ``untextured`` the objects are painted one plain grey and the split is named ``<split>-untextured``.
    """
    folder = Path(folder)
    _require_folder(folder)
    split = split or folder.name
    if untextured:
        split = f"{split}-untextured"
    family = f"user:{folder.name}" + ("-untextured" if untextured else "")
    out = []
    for spec in _urdf_specs(_object_folders(folder)):
        out.append(CatalogObject(f"{split}-{spec.name}", family, split, spec))
    for mesh in sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES):
        out.append(CatalogObject(f"{split}-{mesh.stem}", family, split, ObjectSpec(name=mesh.stem, mesh=str(mesh))))
    if not out:
        raise IosgError("no objects found", source=str(folder),
                        fix="put one sub-folder per object with a .urdf inside, or mesh files (.obj, .stl, .ply)")
    if untextured:
        out = [replace(o, spec=_plain(o.spec)) for o in out]
    return out


def placed(obj: CatalogObject, position, yaw: float, tilt: tuple[float, float] = (0.0, 0.0)) -> ObjectSpec:
    return replace(obj.spec, position=tuple(position), orientation=(tilt[0], tilt[1], yaw), target=False)
