import math

import pytest
import trimesh

from iosg_cli.sim.shapes import DEFAULT_SIZES, SHAPES, arch_opening, make_block, watertight_obj


@pytest.mark.parametrize("shape", SHAPES)
def test_block_volume_matches_geometry(shape, tmp_path):
    sx, sy, sz = DEFAULT_SIZES[shape]
    expected = {
        "cube": sx * sy * sz,
        "cuboid": sx * sy * sz,
        "cylinder": math.pi * sx * sy / 4 * sz,
        "half_cylinder": math.pi * (sx / 2) * sz / 2 * sy,
        "triangle": 0.5 * sx * sz * sy,
    }
    block = make_block(shape)
    assert block.vertices.min(axis=0) == pytest.approx([-sx / 2, -sy / 2, -sz / 2], abs=1e-9)
    assert block.vertices.max(axis=0) == pytest.approx([sx / 2, sy / 2, sz / 2], abs=1e-9)
    path = tmp_path / f"{shape}.obj"
    path.write_text(watertight_obj(shape))
    mesh = trimesh.load(path, force="mesh")
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(block.volume(), rel=0.02)
    if shape in expected:
        assert block.volume() == pytest.approx(expected[shape], rel=0.03)
        assert mesh.is_convex
    else:
        w, h = arch_opening(DEFAULT_SIZES["arch"])
        r = w / 2
        opening = w * (h - r) + math.pi * r * r / 2
        assert block.volume() == pytest.approx(sy * (sx * sz - opening), rel=0.03)
        assert not mesh.is_convex


def test_unknown_shape():
    with pytest.raises(ValueError, match="unknown block shape"):
        make_block("sphere")
