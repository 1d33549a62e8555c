"""Alternative readings of the Asset profile's mesh structures (docs/mesh.md 7.2.1, 8.1.4-8.1.7).

Part of :data:`famc.conformance.mutations.MUTATIONS`; the Asset-profile
streams c20–c25 must kill each one.  Written like the other mutations:
an exact replacement of one source snippet of the reference decoder, as the
fields of :class:`~famc.conformance.mutations.Mutation` (name, clause,
reading, file, old, new), which wraps them (this module imports nothing of
it, so either can be imported first).
"""
from __future__ import annotations

_MK = "bitstream/mesh_kernels.py"
_CK = "bitstream/copies_kernels.py"
_CP = "bitstream/copies.py"
_TK = "bitstream/texcoord_kernels.py"
_TC = "bitstream/texcoords.py"
_MAT = "bitstream/material_kernels.py"
_PR = "bitstream/process.py"
_PK = "bitstream/polygon_kernels.py"
_VO = "bitstream/vertex_order.py"
_WK = "bitstream/corner_copies_kernels.py"
_MESH = "bitstream/mesh.py"
_DG = "bitstream/diagonals.py"
_SK = "bitstream/seam_kernels.py"

ASSET_READINGS: tuple[tuple[str, str, str, str, str, str], ...] = (
    ("welded_flag_without_diagonals_only", "7.2.1", "welded_faces_flag is present only with "
             "polygon_diagonals_flag 0 (the welded form read as excluding the diagonals).", _MESH,
             "    if s.vertex_copies_flag:\n        rw.flag(s, \"welded_faces_flag\")",
             "    if s.vertex_copies_flag and not s.polygon_diagonals_flag:\n        rw.flag(s, \"welded_faces_flag\")"),
    ("welded_diagonals_over_welded", "8.1.4.2", "With welded_faces_flag 1, polygon_diagonals( ) "
             "walks the welded triangles of mesh_faces( ), not the output triangles corner_copies( ) "
             "rebuilt.", _DG,
             "        return decode_diagonals(dec, s.faces, s.output_vertices)[0]",
             "        return decode_diagonals(dec, s.welded_faces if s.welded_faces_flag else s.faces,\n"
             "                                s.output_vertices)[0]"),
    ("welded_copies_near_is_latest", "7.2.5.1", "copy_near_idx 0 names the latest head, not the "
             "group of the previous output vertex (the two candidates swapped).", _WK,
             "                if p == 0:\n                    h = near",
             "                if p == 0:\n                    h = latest"),
    ("welded_copies_flag_ctx_prev_only", "7.2.5.1", "copy_flag's context ignores whether the "
             "latest head has a copy (wFlagCtx 0 or 2 only).", _WK,
             "+ (1 if work[2, latest] > 1 else 0)", "+ 0"),
    ("corner_copies_rank_with_pred", "8.1.8", "corner_copy_rank counts among all k members, the "
             "predicted one included (no skip over it).", _WK,
             "                m = mem[ptr[g] + (x if x < pr else x + 1)]",
             "                m = mem[ptr[g] + min(x, k - 1)]"),
    ("corner_copies_edge_any_member", "8.1.8", "Rule 1 takes the edge's newest triangle whatever "
             "member it used at the known corner (the agreement test left out).", _WK,
             "            if m >= 0 and other == faces[f, i]:", "            if m >= 0:"),
    ("corner_copies_last_ignored", "8.1.8", "Without an edge the prediction is the group's first "
             "member, not the member last used.", _WK,
             "    if last[g] >= 0:\n        return last[g], 0", "    if False:\n        return last[g], 0"),
    ("corner_copies_fan_not_inferred", "8.1.8", "A fan's continuing triangle codes its corners 0 and "
             "1 like the others (fan inference read as mesh_faces( )'s only).", _WK,
             "            if k == 1 or (fan[f] != 0 and j < 2):\n                continue",
             "            if k == 1:\n                continue"),
    ("fan_corner1_from_corner1", "8.1.4", "A continued fan's corner 1 is corner 1 of the "
             "previous triangle, not its corner 2 (the fan's 'previous edge' read as the previous "
             "triangle's second corner).", _MK,
             "                faces[f, 1] = faces[f - 1, 2]", "                faces[f, 1] = faces[f - 1, 1]"),
    ("fan_context_ignores_shared_edge", "8.1.4", "face_fan_flag's context never takes the "
             "shared-edge class 3 (the edge test read as informative).", _MK,
             "    if _edge_elsewhere(faces, head, nxt, f - 1):\n        return CTX_FAN + 3",
             "    if False:\n        return CTX_FAN + 3"),
    ("diagonal_start_kept", "8.1.4.2", "A join leaves the polygon's start where it was when "
             "that half-edge becomes a diagonal (the start read as a corner, not a half-edge).", _PK,
             "    if s == e:           # e left a; so does the half-edge after its twin\n"
             "        poly[P_START, r] = ne2\n    elif s == e2:",
             "    if False:\n        poly[P_START, r] = ne2\n    elif False:"),
    ("diagonal_context_no_previous", "8.1.4.2", "diagCtx ignores whether the twin is in the "
             "previous triangle (r always 0).", _PK,
             "+ (1 if u == t - 1 else 0)", "+ 0"),
    ("diagonal_join_keeps_later", "8.1.4.2", "The joined polygon takes the later first "
             "triangle (polygons listed by their last-started triangle).", _PK,
             "    r, o = (pu, pt) if pu < pt else (pt, pu)", "    r, o = (pt, pu) if pu < pt else (pu, pt)"),
    ("copies_farther_side_first", "8.1.5", "On equal distance the next side's entries come "
             "first (the tie-break read the other way).", _CK,
             "    if dn > 0 and (dp == 0 or dn < dp):", "    if dn > 0 and (dp == 0 or dn <= dp):"),
    ("copies_no_single_member_priority", "8.1.5", "Candidates keep their entry order; groups "
             "of a single member are not put first.", _CK,
             "            if (work[W_SIZE, h] == 1) != single or n >= MAX_COPY_CAND:",
             "            if not single or n >= MAX_COPY_CAND:"),
    ("copies_walk_7_steps", "8.1.5", "The loop walk from v stops after 7 steps, not "
             "MAX_STEPS = 8.", _CK, "MAX_STEPS = 8 ", "MAX_STEPS = 7 "),
    ("coded_index_by_last_member", "8.1.5", "A copy takes the number of the group's last "
             "member instead of its first (coded vertices numbered at their last copy).", _CP,
             "    head = f == np.arange(f.size)\n    return (np.cumsum(head) - 1)[f]",
             "    head = f == np.arange(f.size)\n    return (np.cumsum(head) - 1)[np.maximum.accumulate(f)]"),
    ("vertex_order_flag_ignored", "8.1.5.1", "vertex_order_flag read but the coded vertices "
             "kept in output order (the traversal read as informative).", _VO,
             "    return place[rank]", "    return rank"),
    ("vertex_order_latest_parent", "8.1.5.1", "A vertex queued by two vertices of one level "
             "takes the place of the later one (the queue read as a set of levels).", _VO,
             "        _, first = np.unique(cand, return_index=True)",
             "        _, first = np.unique(cand[::-1], return_index=True)\n"
             "        first = cand.size - 1 - first"),
    ("vertex_order_neighbours_descending", "8.1.5.1", "Neighbours are queued in decreasing "
             "index.", _VO,
             "    return np.stack([key // n, key % n], axis=1)",
             "    u = np.stack([key // n, key % n], axis=1)\n    return u[np.lexsort((-u[:, 1], u[:, 0]))]"),
    ("texcoord_mean_round_down", "8.1.6", "The mean prediction of a texture coordinate is "
             "Floor(s / n), not Floor((2s + n) / (2n)).", _TK,
             "    return n, (2 * s + n) // (2 * n)", "    return n, s // n"),
    ("texcoord_old_from_last_new", "8.1.6", "tc_old_delta counts from the last entry allocated "
             "(lastNew + 1), not from the previous corner's entry (prevEntry + 1).", _TK,
             "            e = prev_entry + 1 + _uegk(mode, st, data, out, ctx, acc, trace, target - (prev_entry + 1),",
             "            e = last_new + 1 + _uegk(mode, st, data, out, ctx, acc, trace, target - (last_new + 1),"),
    ("texcoord_key_sign_plain", "8.1.6", "The lossless key maps a negative binary32 by "
             "setting the sign bit only (b XOR 0x80000000 for both signs).", _TC,
             "    return np.where(k >= 0x80000000, k ^ 0x80000000, k ^ 0xFFFFFFFF).astype(np.uint32)",
             "    return (k ^ 0x80000000).astype(np.uint32)"),
    ("material_rank_inclusive", "8.1.7", "face_material_idx r names material r when r <= "
             "prev (the rank counted with prev).", _MAT,
             "                m = r if r < prev else r + 1", "                m = r if r <= prev else r + 1"),
    ("seam_flag_at_both_half_edges", "8.1.9", "An interior edge's seam_flag is read at each of its "
             "two half-edges, not at the first only.", _SK,
             "            if t < 0 or t // 3 <= f:", "            if t < 0 or t // 3 == f:"),
    ("seam_state_no_last_edge", "8.1.9", "An end's state ignores whether the edge is its last "
             "interior edge (states 1 and 3 read as 0 and 2).", _SK,
             "    return 2 * s + (1 if vwork[VW_KNOWN, x] + 1 == degree[x] else 0)", "    return 2 * s"),
    ("seam_border_read_as_interior", "8.1.9", "A border vertex's states are those of an interior "
             "vertex (no states 5-7).", _SK,
             "    if border[x] != 0:\n        return 5 + s", "    if False:\n        return 5 + s"),
    ("seam_wedges_by_last_corner", "8.1.9", "A vertex's wedges are ordered by their largest "
             "corner, not their smallest.", _SK,
             "    if r1 < r2:\n        cwork[CW_PARENT, r2] = r1\n    elif r2 < r1:\n        cwork[CW_PARENT, r1] = r2",
             "    if r1 > r2:\n        cwork[CW_PARENT, r2] = r1\n    elif r2 > r1:\n        cwork[CW_PARENT, r1] = r2"),
    ("wedge_swap_context_none", "8.1.9", "wedge_swap_flag has one context (swapCtx read as 0).", _SK,
             "CTX_SWAP + _swap_context(welded, cwork, vwork, g, c0)", "CTX_SWAP + 0"),
    ("wedge_member_idx_descending", "8.1.9", "wedge_member_idx counts the members left in "
             "decreasing order.", _SK,
             "                cwork[CW_MEMBER, c] = cwork[CW_REM, idx]",
             "                cwork[CW_MEMBER, c] = cwork[CW_REM, n - 1 - idx]\n                idx = n - 1 - idx"),
)

__all__ = ["ASSET_READINGS"]
