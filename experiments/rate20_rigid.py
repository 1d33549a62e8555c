"""Issue 14 (helper rate20), lead A: would a lower-dimensional part motion (rotation + stretch)
code the linear parts cheaper?  Open-loop estimate before building anything.

    python experiments/rate20_rigid.py --qp 30 --sequences cow horse-gallop chicken dance

For each segment of the encoder's model (``build_model`` at the rules of ``--qp``, the rule's
``linear_bits``):

1. **today**: the encoder's RD quantiser (``rdo_quantise``, weights chosen as shipped); the
   transform bits per class (diagonal / off-diagonal / translation) as the walk's counting
   sink charges them (``closed_loop``'s class bits) and the S-weighted squared error.
2. **where the innovation lies**: the innovation ``d = x* − pred`` of the linear part (the
   fitted target less the decoder's prediction from the decoded frames; today's tq, modes and
   weights) expressed in an orthonormal basis of the 9 entries adapted to the predicted
   linear part ``P = pred_L``: 3 rotation directions (``vec(G_i P)``, G_i the skew generators:
   the tangent of ``R P``), the uniform scale ``vec(P)`` (orthogonal to them because
   ``tr(G P Pᵀ) = 0``), and 5 directions of anisotropic stretch / shear.  Prints the mean square
   per dimension of each group in quantiser units, the medians of |coordinate|, and the share
   of (part, frame)s whose 5 stretch coordinates all round to 0 (where a per-part "rigid, no
   correction" signal would save their bits): a rigid part has its innovation in the 3
   rotation dimensions, an unconstrained one spreads it evenly (1/9 per dimension).
   Beside it, straight from the input: the RMS vertex error (grid units, every 4th frame) left
   by each part's own best affine, similarity and rigid fit (no skinning weights), against the
   residual step.
3. **representations, same closed loop with plain rounding** (weights 0, today's modes; the
   only difference is the basis the 9 linear values are rounded and coded in):
   ``entries`` rounds the 9 entries (today's syntax); ``rot+stretch`` rounds the 9 coordinates
   in the basis of 2 (orthonormal: the same rounding error); ``rot+scale`` keeps rotation and
   uniform scale (4 DOF; the other 5 are never coded); ``rot`` the 3 rotation coordinates.
   Bits by the generic coder of ``transform_stats.py`` with the shipped contexts (previous
   frame's and parent's residual of the same coordinate; class 0 = rotation (+ scale),
   1 = the rest, 2 = translations), and the S-weighted squared error against the fit: a
   dropped dimension's error is what the residual coder must pay for.

The fitted targets are the encoder's (skinning-refitted) transforms; they are not re-fitted
under the constrained model (a rigid fit of the vertices would do at most slightly better
than dropping the dimensions of this fit, which the S-weighted error prices).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "benchmarks"))
from transfer import TUNING, sequences  # noqa: E402
from xform17_prediction import shipped_bits  # noqa: E402

from famc.bitstream import process  # noqa: E402
from famc.bitstream.transform_coding import part_parents, transform_limits  # noqa: E402
from famc.encoder import transform_rdo, transforms  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.pipeline import build_model  # noqa: E402

_G = np.zeros((3, 3, 3))
for _i, (_a, _b) in enumerate(((1, 2), (2, 0), (0, 1))):
    _G[_i, _a, _b], _G[_i, _b, _a] = 1.0, -1.0
#: where the coordinates of the adapted basis go among the 12 columns of the generic coder
#: (class 0 columns 0, 4, 8 = rotation; class 1 columns = scale then stretch)
ROT_COLS, REST_COLS = np.array([0, 4, 8]), np.array([1, 2, 3, 5, 6, 7])


def adapted_basis(P: np.ndarray) -> np.ndarray:
    """(K, 9, 9) orthonormal bases: columns 0-2 span the rotation tangent at P (K, 3, 3),
    column 3 is vec(P) normalised, columns 4-8 the rest (QR of [vec(G_i P), vec(P), I])."""
    K = P.shape[0]
    tang = np.einsum("iab,kbc->kiac", _G, P).reshape(K, 3, 9)
    cols = np.concatenate([tang, P.reshape(K, 1, 9), np.broadcast_to(np.eye(9), (K, 9, 9))], axis=1)
    Q, R = np.linalg.qr(np.transpose(cols, (0, 2, 1)))          # (K, 9, 9), (K, 9, 13)
    sign = np.sign(np.diagonal(R[:, :, :9], axis1=1, axis2=2))
    sign[sign == 0] = 1.0
    return Q * sign[:, None, :]


def temporal_pred(x: np.ndarray, n: int, ident: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """7.4.3.2's temporal prediction on float values (the constrained variants decode to floats)."""
    if n == 0:
        return ident.astype(np.float64)
    if n == 1:
        return x[0].copy()
    m = modes[transforms.ENTRY_CLASS]
    return x[n - 1] + m * (x[n - 1] - x[n - 2]) / 2.0


def plain_loop(target, ident, modes, keep: int | None):
    """Closed loop with plain rounding; ``keep`` None = the 12 entries, else the number of adapted
    coordinates of the linear part coded (9, 4 or 3).  Returns (decoded (N, K, 12), coded integers)."""
    N, K, _ = target.shape
    x = np.zeros(target.shape)
    coded = np.zeros(target.shape, dtype=np.int64)
    for n in range(N):
        pred = temporal_pred(x, n, ident, modes)
        d = target[n] - pred
        if keep is None:
            c = np.sign(d) * np.floor(np.abs(d) + 0.5)
            x[n] = pred + c
            coded[n] = c
            continue
        B = adapted_basis(pred[:, :9].reshape(K, 3, 3))
        coef = np.einsum("kij,ki->kj", B, d[:, :9])
        q = np.sign(coef) * np.floor(np.abs(coef) + 0.5)
        q[:, keep:] = 0
        x[n, :, :9] = pred[:, :9] + np.einsum("kij,kj->ki", B, q)
        ct = np.sign(d[:, 9:]) * np.floor(np.abs(d[:, 9:]) + 0.5)
        x[n, :, 9:] = pred[:, 9:] + ct
        coded[n, :, 9:] = ct
        coded[n, :, ROT_COLS] = q[:, :3].T
        coded[n, :, REST_COLS] = q[:, 3:].T
    return x, coded


def energy_split(tq, target, ident, modes, parent, weights) -> tuple[np.ndarray, np.ndarray]:
    """Sum of squared innovation coordinates (rotation 3, scale 1, other 5) and count of frames;
    and (N, K, 9) |coordinates| (for the medians and the all-zero count of the stretch)."""
    N, K, _ = tq.shape
    out = np.zeros(4)
    mags = np.zeros((N, K, 9))
    for n in range(N):
        pred = transforms.predict_frame(tq, n, ident, modes, parent, weights).astype(np.float64)
        d = target[n, :, :9] - pred[:, :9]
        B = adapted_basis(pred[:, :9].reshape(K, 3, 3))
        coef = np.einsum("kij,ki->kj", B, d)
        mags[n] = np.abs(coef)
        coef2 = coef ** 2
        out += (coef2[:, :3].sum(), coef2[:, 3].sum(), coef2[:, 4:].sum(), K)
    return out, mags


def vertex_rigidity(model, step: int = 4) -> np.ndarray:
    """Per part (K, 3): mean squared vertex residual (every ``step``-th frame, grid units²) after
    its own best affine, similarity (rotation, uniform scale, translation) and rigid fit to the
    input positions (the partition alone, before skinning weights)."""
    q1 = np.asarray(model.mesh.q1, dtype=np.float64)
    labels = np.asarray(model.skin.labels)
    K = model.skin.num_parts
    out = np.zeros((K, 3))
    F = model.grid.shape[0]
    frames = np.asarray(model.grid[0:F], dtype=np.float64)[::step]
    for k in range(K):
        v = np.flatnonzero(labels == k)
        X = q1[v] - q1[v].mean(axis=0)
        H = np.concatenate([X, np.ones((len(v), 1))], axis=1)
        for Y in frames[:, v]:
            coef, *_ = np.linalg.lstsq(H, Y, rcond=None)
            out[k, 0] += float(np.square(H @ coef - Y).sum())
            Yc = Y - Y.mean(axis=0)
            U, sig, Wt = np.linalg.svd(Yc.T @ X)
            D = np.ones(3)
            D[2] = np.sign(np.linalg.det(U @ Wt)) or 1.0
            R = (U * D) @ Wt
            scale = float((sig * D).sum() / max(np.square(X).sum(), 1e-12))
            out[k, 1] += float(np.square(scale * X @ R.T - Yc).sum())
            out[k, 2] += float(np.square(X @ R.T - Yc).sum())
        out[k] /= max(len(v), 1) * frames.shape[0]
    return out


def run(name, frames, faces, qp) -> None:
    model, _, cfg = build_model(frames, faces, EncoderConfig(qp=qp, jobs=1).resolved(), None)
    bl, bt = cfg.linear_bits, cfg.translation_bits
    K = model.skin.num_parts
    ident = process.identity_transforms(model.centroids, bl, bt)
    parent = part_parents(model.mesh.coded_faces, model.skin.labels, K)
    S = model.sensitivity.copy()
    S[:, :9] /= float(4 ** bl)
    S[:, 9:] /= float(4 ** bt)
    lam = cfg.transform_lambda * (cfg.residual_qstep / 16.0) ** 2
    lin_max, tr_max = transform_limits(bl, bt)
    limits = np.array([lin_max] * 9 + [tr_max] * 3, dtype=np.int64)
    seq = model.ctx.seq
    cls_bits, err_today, energy = np.zeros(3), 0.0, np.zeros(4)
    var_bits, var_err, mags = {}, {}, []
    for s in range(seq.num_segments):
        first, end = seq.segment_range(s)
        target = np.array(model.transforms[first:end], dtype=np.float64)
        target[..., :9] *= float(1 << bl)
        target[..., 9:] *= float(1 << bt)
        tq, modes, w = transform_rdo.rdo_quantise(target, ident, S, lam, bl, bt, parent=parent)
        _, b = transform_rdo.closed_loop(target, ident, modes, parent, S, lam, limits, w)
        cls_bits += b
        err_today += float((S[None] * (tq - target) ** 2).sum())
        en_s, m = energy_split(tq, target, ident, modes, parent, w)
        energy += en_s
        mags.append(m.reshape(-1, 9))
        for label, keep in (("entries", None), ("rot+stretch", 9), ("rot+scale", 4), ("rot", 3)):
            x, coded = plain_loop(target, ident, modes, keep)
            var_bits[label] = var_bits.get(label, 0.0) + shipped_bits(coded, parent)
            var_err[label] = var_err.get(label, 0.0) + float((S[None] * (x - target) ** 2).sum())
    tot = cls_bits.sum()
    e = energy[:3] / energy[3] / np.array([3, 1, 5])
    print(f"{name:<13} qp {qp} K {K:>3} bl {bl}  today {tot / 8:8.0f} B, by class diag/off/transl "
          + "/".join(f"{v / tot:.3f}" for v in cls_bits) + f"  S-err {err_today:.4g}")
    print(f"   innovation mean square per dimension (quantiser units²): rotation {e[0]:.2f}, "
          f"scale {e[1]:.2f}, other 5 {e[2]:.2f}  (rotation share of the energy "
          f"{energy[0] / energy[:3].sum():.3f}; 3/9 = 0.333 if isotropic)")
    m = np.concatenate(mags)
    med = np.median(m, axis=0)
    rigid = (m[:, 4:] < 0.5).all(axis=1)
    rigid_scaled = rigid & (m[:, 3] < 0.5)
    print(f"   median |coordinate|: rotation {med[:3].mean():.2f}, scale {med[3]:.2f}, other 5 {med[4:].mean():.2f};"
          f" (part, frame)s whose 5 stretch coordinates all round to 0: {rigid.mean():.3f} "
          f"(and the scale too: {rigid_scaled.mean():.3f})")
    per_part = vertex_rigidity(model)
    sizes = np.bincount(model.skin.labels, minlength=K)
    rig = np.sqrt((per_part * sizes[:, None]).sum(axis=0) / sizes.sum())
    delta = cfg.residual_qstep / 16
    print(f"   vertex RMS after each part's own fit to the input (grid units; residual step "
          f"{delta:.1f}): affine {rig[0]:.2f}, similarity {rig[1]:.2f}, rigid {rig[2]:.2f}")
    extra = per_part[:, 1] - per_part[:, 0]        # what a similarity motion adds, per vertex-frame
    for frac in (0.25, 1.0):
        near = extra <= (frac * delta) ** 2
        print(f"   parts whose similarity fit adds <= ({frac:g} Δ)² per vertex and frame: "
              f"{int(near.sum())}/{K} ({near.mean():.3f}; {sizes[near].sum() / sizes.sum():.3f} of the vertices)")
    ref_b, ref_e = var_bits["entries"], var_err["entries"]
    print(f"   plain-rounding loop: entries {ref_b / 8:.0f} B, S-err {ref_e:.4g};  " + "  ".join(
        f"{k} bits {var_bits[k] / ref_b:.3f} err {var_err[k] / ref_e:.2f}" for k in var_bits if k != "entries"),
        flush=True)


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--qp", type=int, nargs="+", default=[30])
    p.add_argument("--sequences", nargs="+", default=list(TUNING))
    a = p.parse_args()
    data = sequences("tuning")
    for name in a.sequences:
        frames, faces = data[name]
        for qp in a.qp:
            run(name, frames, faces, qp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
