"""The bulk structures' syntax tables (famc.conformance.bulk_syntax) against the walks' element traces.

The tables in docs/ are rendered from the descriptions (tests/test_spec_sync.py); here every
described walk's trace on conformance streams must follow its description, so a walk and its
table cannot disagree without a test failing.
"""
from __future__ import annotations

import pytest
from walk_checks import element, traced_units

from famc.bitstream.units import UnitType
from famc.conformance import bulk_syntax as bs

#: Streams whose traces reach every described element, with the unit types holding the walks.
CASES = [("famc_c18_part_corners", UnitType.SKINNING_MODEL, ("part_labels", "vertex_influences")),
         ("famc_c19_residual_corners", UnitType.ANIMATION_SEGMENT, ("segment_transforms", "segment_residuals")),
         ("famc_c20_asset_seams", UnitType.MESH, ("mesh_faces", "polygon_diagonals", "vertex_copies",
                                                  "mesh_first_frame", "corner_texcoords", "face_materials")),
         ("famc_c21_asset_lossless", UnitType.MESH, ("mesh_faces",)),      # polygons as fans
         ("famc_c22_asset_shared_uvs", UnitType.MESH, ("corner_texcoords",)),   # tc_old_delta
         ("famc_c23_asset_welded", UnitType.MESH, ("welded_vertex_copies", "corner_copies")),
         ("famc_c25_asset_seam_edges", UnitType.MESH, ("seam_edges",))]


def _tokens(lines: list, walk: str) -> list[bs.Token]:
    names = set(bs.elements(bs.WALKS[walk].body))
    return [(e.name, e.idx, e.ctx) for e in map(element, lines) if e is not None and e.name in names]


def _blocks() -> dict[str, list[list[bs.Token]]]:
    out: dict[str, list[list[bs.Token]]] = {}
    for stream, unit_type, walks in CASES:
        for _, _, lines in traced_units(stream, unit_type):
            for walk in walks:
                out.setdefault(walk, []).append(_tokens(lines, walk))
    return out


BLOCKS = _blocks()


def test_every_walk_is_described_and_checked():
    assert set(BLOCKS) == set(bs.WALKS)


@pytest.mark.parametrize("walk", sorted(bs.WALKS))
def test_the_walk_follows_its_table(walk):
    seen = set()
    for tokens in BLOCKS[walk]:
        bs.match(walk, tokens)
        seen |= {t[0] for t in tokens}
    assert seen == set(bs.elements(bs.WALKS[walk].body)), "the streams reach every element of the table"


def test_a_table_that_disagrees_with_the_walk_fails():
    walk = "segment_residuals"
    tokens = max(BLOCKS[walk], key=len)
    swapped = bs.Walk(walk, (bs.For("k", (bs.El("band_sig_flag", ("k",)),), "k"),))
    with pytest.raises(bs.SyntaxMismatch):           # the vertex loop left out
        bs.WALKS[walk] = swapped
        try:
            bs.match(walk, tokens)
        finally:
            bs.WALKS[walk] = bs.SEGMENT_RESIDUALS
    bs.match(walk, tokens)
    reordered = list(tokens)
    i = next(j for j, t in enumerate(reordered) if t[0] == "coeff_gt1_flag")
    reordered[i], reordered[i + 1] = reordered[i + 1], reordered[i]      # gt1 after its sign
    with pytest.raises(bs.SyntaxMismatch):
        bs.match(walk, reordered)
    with pytest.raises(bs.SyntaxMismatch, match="indices"):
        bs.match(walk, [(tokens[0][0], (0, 0), tokens[0][2])] + tokens[1:])
    lsb = [t for t in max(BLOCKS["segment_transforms"], key=len)]
    j = next(j for j, t in enumerate(lsb) if t[0] == "transform_residual_abs_lsb")
    lsb[j] = (lsb[j][0], lsb[j][1], 5)                 # a bypass element traced with a context
    with pytest.raises(bs.SyntaxMismatch, match="bypass"):
        bs.match("segment_transforms", lsb)
