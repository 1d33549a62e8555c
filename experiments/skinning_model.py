import sys, time, types
import numpy as np
from famc.encoder.formats import read_animation
from famc.encoder.segmentation import segment
from famc.encoder.skinning import influence_sets, sparsify, predict, prediction_error, partition_influences
from famc.encoder.skinning_quant import quantise_skinning, outside_candidates, dequantised_weights, coded_bits
from famc.conformance.corners import padded_candidates
from famc.bitstream.skinning_model import SkinningModelPayload, skinning_model
from famc.bitstream.stream import DecodingContext
from famc.bitstream.syntax import SyntaxWriter, SyntaxReader
from famc.bitstream.bitio import BitReader, BitWriter
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.units import UnitType
D = "/work/shared/data/"
W = int(sys.argv[2]) if len(sys.argv) > 2 else 8
for name in sys.argv[1].split(","):
    anim = read_animation(D + name + ".obj", D + name + ".pc2")
    frames = anim.frames.astype(np.float64); faces = anim.faces
    F, V, _ = frames.shape
    t = time.time(); seg = segment(frames, faces, 0.003); tseg = time.time() - t
    K = seg.num_parts; T = seg.transforms; X1 = frames[0]
    idx0, val0 = influence_sets(faces, seg.labels, K)
    pc = padded_candidates(faces, seg.labels, K)
    a = np.sort(np.where(val0[:, 1:], idx0[:, 1:], -1), axis=1)[:, ::-1]
    b = np.sort(pc, axis=1)[:, ::-1]
    w_ = max(a.shape[1], b.shape[1]); pad = lambda x: np.pad(x, ((0,0),(0,w_-x.shape[1])), constant_values=-1)
    agree = np.array_equal(pad(a), pad(b))
    one = partition_influences(seg.labels)
    e_part = prediction_error(frames, predict(T, X1, one[0], one[2]))
    idx, val, w = sparsify(frames, X1, T, (idx0, val0), 3, min_gain=3e-4)
    e_float = prediction_error(frames, predict(T, X1, idx, w))
    out = outside_candidates(seg.labels, K, faces, idx, val)
    t = time.time()
    p = SkinningModelPayload(**quantise_skinning(seg.labels, K, faces, w, idx, W, 3, valid=val, frames=frames, X1=X1, transforms=T))
    tq = time.time() - t
    p_noref = SkinningModelPayload(**quantise_skinning(seg.labels, K, faces, w, idx, W, 3, valid=val))
    qi, qw = dequantised_weights(p); e_q = prediction_error(frames, predict(T, X1, qi, qw))
    qi, qw = dequantised_weights(p_noref); e_qn = prediction_error(frames, predict(T, X1, qi, qw))
    ctx = DecodingContext(seq=SequenceHeader(num_vertices=V, num_faces=len(faces), num_frames=F))
    ctx.by_type[int(UnitType.MESH)] = types.SimpleNamespace(faces=faces, q1=None)
    p.ctx = ctx
    t = time.time(); wr = SyntaxWriter(BitWriter()); skinning_model(wr, p); wr.byte_alignment(); data = wr.w.to_bytes(); te = time.time() - t
    t = time.time(); back = SkinningModelPayload(ctx=ctx); skinning_model(SyntaxReader(BitReader(data)), back); td = time.time() - t
    bits = coded_bits(p)
    nw = int((p.influences[:, 1:] >= 0).sum())
    print(f"{name}: F={F} V={V} K={K} seg {tseg:.0f}s theta agree={agree} outside={out} | err part {e_part*1e3:.4f} float {e_float*1e3:.4f} "
          f"q{W}+refit {e_q*1e3:.4f} q{W} norefit {e_qn*1e3:.4f} | {len(data)} bytes, {8*len(data)/V:.2f} bpv "
          f"(labels {bits['part_labels']/V:.3f} bpv, infl {bits['vertex_influences']/V:.3f} bpv, {nw/V:.2f} weights/v, {bits['vertex_influences']/max(nw,1):.2f} bits/weight) "
          f"rt={back == p} enc {te:.2f}s dec {td:.2f}s quant {tq:.2f}s", flush=True)
    np.savez(f"/tmp/sk/{name}.npz", labels=seg.labels, K=K, faces=faces, idx=idx, val=val, w=w, infl=p.influences, wts=p.weights)
