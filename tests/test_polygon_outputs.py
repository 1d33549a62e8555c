"""OBJ and GLB output of a stream whose polygons carry their own diagonals (8.1.4.2).

With ``polygon_diagonals( )`` the decoded triangles (``Animation.faces``) are
the polygons' coded triangulation, not their fans.  The OBJ and glTF writers
refused them ("the faces are not the fan triangles of the surface's
polygons"), so ``famc-decode -o DEC.glb``, ``-o 'dec/%04d.obj'`` and
``--mesh DEC.obj`` failed on every quad asset.  They now accept any
triangulation of the polygons and still refuse triangles that are not one.
"""
from __future__ import annotations

import numpy as np
import pytest

from famc.bitstream.fileio import OutputError
from famc.bitstream.surface import Polygons, Surface
from famc.decoder import decode
from famc.decoder.cli import main as decode_main
from famc.decoder.formats import write_glb, write_obj, write_pc2
from famc.encoder.cli import main as encode_main
from famc.encoder.formats import read_animation

NX, NY, FRAMES = 5, 4, 4


@pytest.fixture(scope="module")
def quads(tmp_path_factory):
    """A waving grid of quads with UVs as OBJ + PC2, its stream and the decoded animation.

    The grid is sheared so that every quad's fan from its first corner takes the longer
    diagonal: the free triangulation with polygon_diagonals( ) then prices clearly below
    the fans (by about 210 bits; an unsheared grid's forms tie within a few bits)."""
    d = tmp_path_factory.mktemp("quads")
    xs, ys = np.meshgrid(np.arange(NX, dtype=np.float64), np.arange(NY, dtype=np.float64))
    base = np.stack([xs.ravel() + 0.5 * ys.ravel(), ys.ravel(), np.zeros(NX * NY)], axis=1)
    lists = [[j * NX + i, j * NX + i + 1, (j + 1) * NX + i + 1, (j + 1) * NX + i]
             for j in range(NY - 1) for i in range(NX - 1)]
    polygons = Polygons.from_lists(lists)
    uv = (np.stack([xs.ravel(), ys.ravel()], axis=1) / [NX - 1, NY - 1]).astype(np.float32)
    surface = Surface(polygons, uv, polygons.corners.copy())
    frames = np.stack([base + [0, 0, 1] * (0.3 * np.sin(0.7 * base[:, :1] + 0.5 * t))
                       for t in range(FRAMES)]).astype(np.float32)
    write_obj(d / "q.obj", frames[0], polygons.fans()[0], surface=surface)
    write_pc2(d / "q.pc2", frames)
    assert encode_main(["-q", "-i", str(d / "q.obj"), "--cache", str(d / "q.pc2"),
                        "-b", str(d / "q.famc")]) == 0
    anim = decode((d / "q.famc").read_bytes())
    # The case this file is about: the decoded triangles are not the polygons' fans.
    assert not np.array_equal(anim.faces, anim.surface.polygons.fans()[0])
    return d, lists, anim


def _cyclic(p: list[int]) -> tuple[int, ...]:
    i = p.index(min(p))
    return tuple(p[i:] + p[:i])


def test_famc_decode_writes_obj_sequence_mesh_and_glb(quads):
    d, lists, anim = quads
    assert decode_main(["-q", "-b", str(d / "q.famc"), "-o", str(d / "seq" / "%04d.obj")]) == 0
    assert decode_main(["-q", "-b", str(d / "q.famc"), "-o", str(d / "d.pc2"), "--mesh",
                        str(d / "d.obj")]) == 0
    assert decode_main(["-q", "-b", str(d / "q.famc"), "-o", str(d / "d.glb")]) == 0
    for obj in (d / "d.obj", d / "seq" / "0001.obj"):
        back = read_animation(obj, d / "d.pc2" if obj.name == "d.obj" else None)
        assert sorted(map(_cyclic, back.surface.polygons.to_lists())) == sorted(map(_cyclic, lists))
    assert read_animation(d / "d.glb").n_frames == FRAMES


def test_writers_still_refuse_triangles_that_are_no_triangulation(quads, tmp_path):
    _, _, anim = quads
    wrong = anim.faces.copy()
    wrong[0] = [0, 6, 12]               # across polygons: quad 0's mesh-border edges are on no triangle
    for write in (lambda f: write_obj(tmp_path / "x.obj", anim.frames[0], f, surface=anim.surface),
                  lambda f: write_glb(tmp_path / "x.glb", anim.frames, f, 25.0, surface=anim.surface)):
        with pytest.raises(OutputError, match="not a triangulation of the surface's polygons"):
            write(wrong)
        with pytest.raises(OutputError, match="expected 24 triangles"):
            write(anim.faces[:-1])
        write(anim.surface.polygons.fans()[0])          # the fans are a triangulation too
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.glb", "x.obj"]
