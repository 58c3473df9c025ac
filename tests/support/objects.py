"""Object folders in the YCB layout, made of URDF boxes, for tests that need URDFs outside the repository."""

from __future__ import annotations

from pathlib import Path

BOX_URDF = """<?xml version="1.0"?>
<robot name="{name}"><link name="base_link">
  <inertial><mass value="{mass}"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  <visual><geometry><box size="{x} {y} {z}"/></geometry><material name="m"><color rgba="{rgba}"/></material></visual>
  <collision><geometry><box size="{x} {y} {z}"/></geometry></collision>
</link></robot>
"""


def box_folder(root: Path, sizes, colours=("0.9 0.2 0.1 1",), mass: float = 0.2) -> Path:
    """``root/NNN_box/model.urdf`` for each (x, y, z) size, colours taken in turn."""
    for k, (x, y, z) in enumerate(sizes):
        sub = root / f"{k:03d}_box"
        sub.mkdir(parents=True)
        (sub / "model.urdf").write_text(BOX_URDF.format(name=sub.name, x=x, y=y, z=z, mass=mass,
                                                        rgba=colours[k % len(colours)]))
    return root
