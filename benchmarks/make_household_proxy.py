"""Build the household proxy: 9 textured pybullet_data objects in the YCB folder layout.

    python benchmarks/make_household_proxy.py OUT_DIR
    iosg gen-data --out DATA --objects OUT_DIR --only-objects --objects-split household-proxy

One sub-folder per object holding a .urdf (as the public pybullet object
collections are laid out), for `iosg gen-data --objects OUT_DIR`.

This is a small proxy / development set, not held-out household objects: the
objects were picked after earlier results had been seen, only 8 of them render
(9 listed), and some share meshes or textures with the catalogue (the soccer
ball's texture is colors16.png, an image texture of the training blocks; the
textured cube is a cube, as are training blocks; the mug is the mug of the
novel split). Its accuracy says little about real household objects; use a
real held-out set (e.g. YCB) for that.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pybullet_data

ROOT = Path(pybullet_data.getDataPath())
OBJECTS = {  # name: (mesh, scale xyz)
    "duck": ("duck.obj", (0.05, 0.05, 0.05)),
    "soccerball": ("soccerball.obj", (0.06, 0.06, 0.06)),
    "domino": ("domino/domino.obj", (1.0, 1.0, 1.0)),
    "jenga_block": ("jenga/jenga.obj", (0.075, 0.025, 0.015)),
    "textured_cube": ("cube.obj", (0.045, 0.045, 0.045)),
    "mug": ("objects/mug.obj", (0.7, 0.7, 0.7)),
    "lego_brick": ("lego/lego.obj", (0.2, 0.2, 0.2)),
    "torus": ("torus/torus_textured.obj", (0.04, 0.04, 0.04)),
    "teddy": ("teddy2_VHACD_CHs.obj", (0.07, 0.07, 0.07)),
}

URDF = """<?xml version="1.0"?>
<robot name="{name}">
  <link name="base">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="{mesh}" scale="{s[0]} {s[1]} {s[2]}"/></geometry></visual>
    <collision><geometry><mesh filename="{mesh}" scale="{s[0]} {s[1]} {s[2]}"/></geometry></collision>
  </link>
</robot>
"""


def main(out: str) -> None:
    out_dir = Path(out)
    for name, (mesh, scale) in OBJECTS.items():
        path = ROOT / mesh
        if not path.exists():
            continue
        folder = out_dir / name
        folder.mkdir(parents=True, exist_ok=True)
        (folder / f"{name}.urdf").write_text(URDF.format(name=name, mesh=path, s=scale))
    print(f"wrote {len(list(out_dir.iterdir()))} objects under {out_dir}")


if __name__ == "__main__":
    main(sys.argv[1])
