"""asset_mesh._first_frame_bits from the initialised context states against the raw preCtxState (issue 11).

    python experiments/asset12_first_frame_start.py dance chicken cow horse-gallop

For benchmarks/assets.py's quads rows (seed 0, 100/300 charts, both numberings) codes the
surface with either start and prints whether the triangles, the form and the rule are the
same, and how much the raw start overstates the chosen triangles' first frame.  Measured
(session 12): 99-261 B, no choice changed on the 16 rows.  The fix (b6a90ce) was reverted
(5b061fb) because it keeps the fans on tests/test_polygon_outputs.py's 5x4 grid, a tie at
323 B, which that file needs coded with diagonals (experiments/asset12_quad_grid_forms.py).
"""
import sys
import numpy as np
from pathlib import Path
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks")); sys.path.insert(0, str(ROOT / "experiments"))
from assets import DATA, _variants
from famc.encoder.formats import read_animation
from famc.encoder.config import EncoderConfig
from famc.encoder.layout import plan
from famc.encoder import asset_mesh as am
from famc.bitstream import mesh_kernels as mk
from famc.bitstream.mesh import MESH_PRE_CTX_STATE, count_first_frame
from famc.encoder.geometry import quantise_first_frame
def old(layout, triangles, cfg):
    bits = cfg.position_bits
    if layout.rest is None or bits is None:
        return 0.0
    _, _, q1 = quantise_first_frame(layout.rest[layout.kept], bits)
    recipe = mk.prediction_recipe(layout.welded(triangles), layout.num_coded_vertices)
    return count_first_frame(MESH_PRE_CTX_STATE.copy(), q1, recipe, bits)
def new(layout, triangles, cfg):
    """The same price from the block's initialised states (famc.bitstream.diagonals.initial_states)."""
    from famc.bitstream.diagonals import initial_states
    bits = cfg.position_bits
    if layout.rest is None or bits is None:
        return 0.0
    _, _, q1 = quantise_first_frame(layout.rest[layout.kept], bits)
    recipe = mk.prediction_recipe(layout.welded(triangles), layout.num_coded_vertices)
    return count_first_frame(initial_states(), q1, recipe, bits)


for seq in sys.argv[1:]:
    anim = read_animation(DATA / f"{seq}.obj", DATA / f"{seq}.pc2")
    for charts in (100, 300):
        for numbering in ("chart", "vertex"):
            v, _, cases, _ = _variants(anim.frames, anim.faces, charts, 0, numbering)
            cfg = EncoderConfig(qp=30, jobs=1).resolved()
            outs = []
            for fn in (old, new):
                am._first_frame_bits = fn
                layout = plan(v.frames, cases[1][1], cases[1][2])
                tri, fields = am.coded_surface(layout, cfg)
                outs.append((tri, fields["welded_faces_flag"], fields["polygon_diagonals_flag"], layout.connectivity.rule))
            same = np.array_equal(outs[0][0], outs[1][0])
            tri0 = outs[0][0]
            l = plan(v.frames, cases[1][1], cases[1][2])
            print(seq, charts, numbering, "same" if same else "DIFFERENT", outs[0][1:], outs[1][1:],
                  f"bias {(old(l, tri0, cfg) - new(l, tri0, cfg)) / 8:+.1f} B", flush=True)
