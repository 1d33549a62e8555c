"""Is the renumbered output-order model the one a second fit builds? (issue 11) Both, on the asset variants.

    python experiments/vertex_order_twin.py chicken cow dance horse-gallop

For each animation and its seams / quads variants (benchmarks/assets.py's
charts and seeds, 100 and 300 charts), every encode's vertex_order_flag
choice (encoder/vertex_order_choice.py) is spied on: the output-order model
is made both ways — renumbered from the traversal's model and fitted again
on the same partition — and the script prints whether their coded skinning,
quantised transforms, centroids, first frame and faces agree, the largest
difference of the float transforms (grid units), both prices and the CPU
time of each way.
"""
import sys, time
from pathlib import Path
import numpy as np
import famc.encoder.vertex_order_choice as C
from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation
DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def spy(build, layout, labels, columns):
    """vertex_order_choice.choose, with the output-order model made both ways and compared."""
    model, tq, cfg = build(columns(layout), layout.welded(layout.surface.polygons.fans()[0]), labels, layout)
    other = C.output_order_layout(layout)
    t1 = time.process_time()
    tw = C.renumbered(model, tq, cfg, other, columns(other))
    t2 = time.process_time()
    alt, alt_tq, alt_cfg = build(columns(other), other.welded(other.surface.polygons.fans()[0]),
                                 C.transferred_labels(model.skin.labels, layout, other), other)
    t3 = time.process_time()
    if tw is None:
        print("   twin: None (triangulations differ)", flush=True)
    else:
        m2, tq2 = tw
        same = dict(skin=m2.skin == alt.skin, tq=np.array_equal(tq2, alt_tq),
                    A=float(np.abs(m2.transforms - alt.transforms).max()),
                    cent=np.array_equal(m2.centroids, alt.centroids),
                    q1=np.array_equal(m2.mesh.q1, alt.mesh.q1), faces=np.array_equal(m2.mesh.faces, alt.mesh.faces))
        b_tw, b_full, b_1 = C.model_bits(m2, alt_cfg), C.model_bits(alt, alt_cfg), C.model_bits(model, cfg)
        print(f"   {same} price trav {b_1} out full {b_full} twin {b_tw}; twin {t2-t1:.2f}s full {t3-t2:.2f}s", flush=True)
    if C.model_bits(alt, alt_cfg) < C.model_bits(model, cfg):
        return alt, alt_tq, alt_cfg, other
    return model, tq, cfg, layout
C.choose = spy
for name in sys.argv[1:]:
    a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
    print(name, "original", flush=True)
    encode_animation(a.frames, a.faces, EncoderConfig(jobs=1))
    for charts in (100, 300):
        v = split_seams(a.frames, a.faces, grow_charts(a.faces, charts, seed=charts))
        polygons = Polygons.from_lists(merge_quads(v.faces, seed=0))
        for case, faces, surface in [("seams", v.faces, None), ("quads", polygons.fans()[0], Surface(polygons))]:
            print(name, charts, case, flush=True)
            encode_animation(v.frames, faces, EncoderConfig(jobs=1), surface=surface)
