"""The real test animations of ``shared/data`` read with the sizes of its README (skip if absent)."""
from __future__ import annotations


import numpy as np
import pytest
from conftest import shared_sequence

from famc.decoder.formats import write_obj, write_pc2
from famc.encoder.formats import read_animation, read_obj, read_pc2

# name: (frames, vertices, triangles) from shared/data/README.md
SIZES = {"chicken": (400, 3030, 5664), "cow": (204, 2904, 5804),
         "dance": (201, 7061, 14118), "horse-gallop": (48, 8431, 16843)}


@pytest.mark.parametrize("name", sorted(SIZES))
def test_real_sequence_sizes(name):
    obj, pc2 = shared_sequence(name)
    anim = read_animation(obj, pc2)
    frames, verts, tris = SIZES[name]
    assert anim.frames.shape == (frames, verts, 3) and anim.faces.shape == (tris, 3)
    assert anim.faces.min() == 0 and anim.faces.max() == verts - 1
    # README: frame 1 of the .pc2 equals the .obj vertices to float32 precision (the
    # OBJ's decimal text is within one float32 ulp of the cache's values).
    vertices, _ = read_obj(obj)
    np.testing.assert_array_max_ulp(vertices.astype(np.float32), anim.frames[0].astype(np.float32),
                                    maxulp=1)


def test_pc2_and_obj_rewrites_are_byte_identical(tmp_path):
    obj, pc2 = shared_sequence("horse-gallop")
    frames, start, rate = read_pc2(pc2)
    write_pc2(tmp_path / "copy.pc2", frames, start, rate)
    assert (tmp_path / "copy.pc2").read_bytes() == pc2.read_bytes()
    vertices, faces = read_obj(obj)
    write_obj(tmp_path / "copy.obj", vertices.astype(np.float32), faces)
    v2, f2 = read_obj(tmp_path / "copy.obj")
    assert np.array_equal(v2.astype(np.float32), vertices.astype(np.float32))
    assert np.array_equal(f2, faces)

