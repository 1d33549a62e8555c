"""The rate-distortion sweep of famc-eval: runs, results.csv, results.md and the rate-ratio table.

One row per (sequence, method, setting).  Rates are ``8 · bytes / (V · F)``
(BRIEF §4) with the first frame and connectivity counted; ``bpvf_no_mesh``
leaves them out where the method stores them apart (famc, dct, pca), as the
FAMC literature counts.  Rate ratios compare famc with each peer at equal KG
error (:func:`famc.conformance.evaluation.ratio.rate_ratio`).
"""
from __future__ import annotations

import csv
import math
import os
import sys
from dataclasses import asdict, dataclass

import numpy as np

from famc.bitstream.fileio import atomic_write

from famc.conformance.evaluation.methods import DEFAULT_SETTINGS, run_method
from famc.conformance.evaluation.ratio import rate_ratio
from famc.conformance.metrics import animation_surface_distance, compare

__all__ = ["Row", "Sequence", "sweep", "unavailable", "write_csv", "write_markdown", "ratio_table",
           "COLUMNS"]


@dataclass
class Sequence:
    name: str
    frames: np.ndarray      # (F, V, 3)
    faces: np.ndarray       # (T, 3)


@dataclass
class Row:
    sequence: str
    method: str
    setting: int
    bpvf: float
    kg: float
    rmse_rel: float
    encode_s: float
    decode_s: float
    bpvf_no_mesh: float
    max_rel: float
    bytes: int
    parts: int | None
    exact: bool | None
    hausdorff_rel: float = math.nan     # symmetric surface Hausdorff / diagonal (--surface)
    surface_rms_rel: float = math.nan   # symmetric RMS point-to-surface / diagonal (--surface)


COLUMNS = [f for f in Row.__dataclass_fields__]


def _row(seq: Sequence, method: str, setting: int, state: dict, surface_frames: int = 0) -> Row:
    c = run_method(method, seq.frames, seq.faces, setting, state)
    m = compare(seq.frames, c.decoded, c.nbytes,
                None if c.mesh_bytes is None else c.nbytes - c.mesh_bytes)
    row = Row(seq.name, method, int(setting), m["bpvf"], m["kg_error"], m["rmse_rel"], c.encode_s,
              c.decode_s, m.get("bpvf_without_mesh", math.nan), m["max_error_rel"], c.nbytes,
              c.parts, c.exact)
    if surface_frames > 0:
        d = animation_surface_distance(seq.frames, c.decoded, seq.faces, frames=surface_frames)
        row.hausdorff_rel, row.surface_rms_rel = d.hausdorff, d.rms
    return row


def unavailable(methods: list[str]) -> dict[str, str]:
    """The methods among ``methods`` that cannot run here, each with what is missing and how
    to install it (one line)."""
    from famc.conformance.evaluation import draco
    if "draco" in methods and not draco.available():
        return {"draco": "DracoPy is not installed, so the Draco column is missing from the "
                         "results; install it with: pip install 'famc[bench]'"}
    return {}


def sweep(sequences: list[Sequence], methods: list[str], settings: dict[str, list[int]] | None = None,
          progress: bool = True, log=sys.stderr, surface_frames: int = 0) -> list[Row]:
    """Run every method at each of its settings on every sequence (famc first, for its part counts).

    ``surface_frames`` > 0 adds the surface distances (MESH style) measured on
    that many evenly spaced frames (about 2 s per frame of 7 000 vertices).

    Methods that cannot run here (Draco without DracoPy) are skipped with a message on ``log``.
    """
    from tqdm import tqdm

    settings = {**DEFAULT_SETTINGS, **(settings or {})}
    methods = sorted(dict.fromkeys(methods), key=lambda m: m != "famc")
    for method, note in unavailable(methods).items():
        print(f"famc-eval: warning: {note}", file=log)
        methods.remove(method)
    jobs = [(s, m, v) for s in sequences for m in methods for v in settings[m]]
    rows: list[Row] = []
    states: dict[str, dict] = {s.name: {} for s in sequences}
    # disable=None: tqdm draws only on a terminal (a log would fill with carriage returns).
    for seq, method, setting in tqdm(jobs, desc="famc-eval", unit="run", disable=None if progress else True):
        rows.append(_row(seq, method, setting, states[seq.name], surface_frames))
    return rows


def write_csv(rows: list[Row], path: str | os.PathLike) -> None:
    with atomic_write(path, "w") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow(asdict(r))


def read_csv(path: str | os.PathLike) -> list[Row]:
    """Rows of a results.csv (to redraw plots or tables without rerunning)."""
    def num(text: str, kind):
        if text in ("", "None"):
            return None
        if kind is bool:
            return text == "True"
        return kind(float(text)) if kind is int else kind(text)
    kinds = {"sequence": str, "method": str, "setting": int, "bytes": int, "parts": int, "exact": bool}
    with open(path, newline="", encoding="utf-8") as fh:
        return [Row(**{k: num(v, kinds.get(k, float)) for k, v in rec.items()}) for rec in csv.DictReader(fh)]


def curve(rows: list[Row], sequence: str, method: str, y: str = "kg") -> list[tuple[float, float]]:
    """``(bpvf, distortion)`` points of one method on one sequence."""
    return [(r.bpvf, getattr(r, y)) for r in rows if r.sequence == sequence and r.method == method]


def ratio_table(rows: list[Row], reference: str = "famc") -> dict[str, dict[str, float | None]]:
    """``{sequence: {peer: rate ratio reference/peer at equal KG}}`` (None: no overlap)."""
    out: dict[str, dict[str, float | None]] = {}
    for seq in dict.fromkeys(r.sequence for r in rows):
        ours = curve(rows, seq, reference)
        peers = [m for m in dict.fromkeys(r.method for r in rows if r.sequence == seq) if m != reference]
        out[seq] = {p: rate_ratio(ours, curve(rows, seq, p)) for p in peers}
    return out


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return "n/a" if math.isnan(v) else f"{v:.4g}"
    return "" if v is None else str(v)


def write_markdown(rows: list[Row], path: str | os.PathLike, reference: str = "famc",
                   missing: dict[str, str] | None = None) -> str:
    """results.md: the rate-ratio table, then every run; returns the text.

    ``missing`` (method -> why, :func:`unavailable`) are named under the title:
    a reader of the table must not take an absent column for a method not asked for.
    """
    table = ratio_table(rows, reference)
    peers = list(dict.fromkeys(p for t in table.values() for p in t))
    notes = [f"**Not run: {method}.** {why}." for method, why in (missing or {}).items()]
    lines = [f"# famc-eval results", "", *(notes and [*notes, ""]),
             f"Rate ratio {reference} / peer at equal KG error (geometric mean over the overlapping "
             "KG range, log-log interpolation; below 1 = famc needs fewer bits; first frame and "
             "connectivity counted for every method):", "",
             "| sequence | " + " | ".join(peers) + " |", "|---" * (len(peers) + 1) + "|"]
    for seq, ratios in table.items():
        lines.append(f"| {seq} | " + " | ".join(
            "n/a" if ratios.get(p) is None else f"{ratios[p]:.3f}" for p in peers) + " |")
    lines += ["", "| " + " | ".join(COLUMNS) + " |", "|---" * len(COLUMNS) + "|"]
    lines += ["| " + " | ".join(_fmt(v) for v in asdict(r).values()) + " |" for r in rows]
    text = "\n".join(lines) + "\n"
    with atomic_write(path, "w") as fh:
        fh.write(text)
    return text
