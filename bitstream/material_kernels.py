"""face_materials( ) (docs/texcoords.md 7.2.7, 8.1.7), written once as a compiled walk.

Per polygon, in polygon order, its material index in 0 .. M (M: no material, as
the OBJ faces before any ``usemtl``): ``face_material_same_flag`` (the previous
polygon's material; the one before the first polygon is M), else
``face_material_idx``, the rank of the material among the M values other than
the previous one.  Conventions of :mod:`famc.bitstream.mesh_kernels`.
"""
from __future__ import annotations


from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.engine import cabac_jit, dec_status
from famc.bitstream.cabac.sink import SINK_COUNT, SINK_DECODE, SINK_ENCODE
from famc.bitstream.mesh_kernels import _flag, _report, _restart, _uegk

CTX_SAME = mk.CTX_MATERIAL           #: face_material_same_flag: +0 after a kept material, +1 after a change
CTX_IDX = CTX_SAME + 2               #: face_material_idx: UEGk prefix, 6 contexts
UCOFF_IDX, K_IDX = 6, 1              #: face_material_idx: UEGk, unsigned

MATERR_NONE, MATERR_INDEX = 0, 1
EL_SAME, EL_IDX = 51, 52
ELEMENT_NAMES = {EL_SAME: "face_material_same_flag", EL_IDX: "face_material_idx"}


@cabac_jit
def walk_face_materials(mode, st, data, out, ctx, acc, trace, materials, num_materials, info):
    """face_materials( ) over the sink ``mode``: decoding fills ``materials`` (P,), encoding
    and counting read it (values in 0 .. M, checked by the caller)."""
    info[0] = MATERR_NONE
    M = num_materials
    if M == 0:
        if mode == SINK_DECODE:
            materials[:] = 0        # every polygon without material; nothing is coded
        return
    prev = M
    changed = 0
    for p in range(materials.shape[0]):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return
        m = materials[p] if mode != SINK_DECODE else prev
        same = _flag(mode, st, data, out, ctx, acc, trace, CTX_SAME + changed, 1 if m == prev else 0, EL_SAME, p, -1)
        if same == 0:
            if M == 1:
                m = 1 - prev        # the only other value
            else:
                r = _uegk(mode, st, data, out, ctx, acc, trace, m if m < prev else m - 1, CTX_IDX, UCOFF_IDX,
                          K_IDX, UCOFF_IDX, False, EL_IDX, p, -1)
                if r > M - 1:
                    _report(info, MATERR_INDEX, p, r, M - 1)
                    return
                m = r if r < prev else r + 1
        else:
            m = prev
        if mode == SINK_DECODE:
            materials[p] = m
        changed = 1 - same
        prev = m


@cabac_jit
def encode_face_materials(es, out, ctx, acc, trace, no_data, materials, num_materials, info):
    """:func:`walk_face_materials` encoding (the ``CabacEncoder.run`` signature)."""
    _restart(acc)
    walk_face_materials(SINK_ENCODE, es, no_data, out, ctx, acc, trace, materials, num_materials, info)


@cabac_jit
def decode_face_materials(ds, data, ctx, acc, trace, no_out, materials, num_materials, info):
    """:func:`walk_face_materials` decoding (the ``CabacDecoder.run`` signature)."""
    walk_face_materials(SINK_DECODE, ds, data, no_out, ctx, acc, trace, materials, num_materials, info)


@cabac_jit
def count_face_materials(st, data, out, ctx, acc, trace, materials, num_materials, info):
    """:func:`walk_face_materials` counting."""
    walk_face_materials(SINK_COUNT, st, data, out, ctx, acc, trace, materials, num_materials, info)


# numba checks only this file's source; mesh_kernels' element helpers and constants and the
# engine are inlined too, so their sources are part of this module's cache stamp.
jitcache.refresh_kernels(__file__, walk_face_materials, depends=(mk.__file__,))

__all__ = ["walk_face_materials", "encode_face_materials", "decode_face_materials", "count_face_materials",
           "CTX_SAME", "CTX_IDX", "UCOFF_IDX", "K_IDX", "MATERR_NONE", "MATERR_INDEX", "ELEMENT_NAMES"]
