"""Rate-distortion and timing plots of a sweep (matplotlib, Agg backend, PNG)."""
from __future__ import annotations

import math
import os

import numpy as np

from famc.conformance.evaluation.sweep import Row, curve
from famc.encoder.segmentation.picture import save_figure

__all__ = ["plot_rd", "plot_times", "METHOD_STYLE"]

METHOD_STYLE = {"famc": ("#d62728", "o", "famc"), "kmeans": ("#1f77b4", "s", "famc, k-means parts"),
                "dct": ("#2ca02c", "^", "DCT of raw positions (no motion model)"),
                "pca": ("#9467bd", "D", "PCA (Alexa & Müller)"), "draco": ("#7f7f7f", "v", "Draco per frame")}


def _figure(ncols: int, nrows: int = 1):
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(4.6 * ncols, 4.0 * nrows), dpi=110)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _plain_log_ticks(axis) -> None:
    """Ticks at 1, 2, 5 × 10^k labelled as plain numbers (matplotlib's minor labels overlap)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
    axis.set_minor_formatter(NullFormatter())


def _style(method: str) -> tuple[str, str, str]:
    return METHOD_STYLE.get(method, ("black", "x", method))


def plot_rd(rows: list[Row], path: str | os.PathLike, y: str = "kg") -> None:
    """One panel per sequence: bpvf (x, log) against ``y`` ("kg" or "rmse_rel", log), a curve per method."""
    seqs = list(dict.fromkeys(r.sequence for r in rows))
    fig, axes = _figure(len(seqs))
    label = {"kg": "KG error (%)", "rmse_rel": "RMSE / bbox diagonal"}[y]
    for ax, seq in zip(axes[0], seqs):
        for method in dict.fromkeys(r.method for r in rows if r.sequence == seq):
            pts = sorted(curve(rows, seq, method, y))
            colour, marker, name = _style(method)
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=marker, color=colour, label=name)
        ax.set_xscale("log")
        ax.set_yscale("log")
        _plain_log_ticks(ax.xaxis)
        _plain_log_ticks(ax.yaxis)
        ax.set_title(seq)
        ax.set_xlabel("rate (bpvf, first frame + connectivity counted)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def _log_limits(values: list[float]) -> tuple[float, float]:
    """A log axis range around the positive ``values``: room for the bars' labels above,
    and at least a factor 10 so that several 1-2-5 ticks fall inside."""
    vals = [v for v in values if np.isfinite(v) and v > 0] or [1.0]
    lo, hi = min(vals) / 2.0, max(vals) * 4.0          # labels above the tallest bar
    if hi / lo < 10.0:
        mid = math.sqrt(lo * hi)
        lo, hi = mid / math.sqrt(10.0), mid * math.sqrt(10.0)
    return lo, hi


def _log_ticks(lo: float, hi: float) -> list[float]:
    """1-2-5 × 10^k ticks in ``[lo, hi]`` (1-2-3-5 when that gives fewer than four)."""
    for subs in ((1, 2, 5), (1, 2, 3, 5), (1, 1.5, 2, 3, 5, 7)):
        ticks = [m * 10.0 ** k for k in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)
                 for m in subs if lo <= m * 10.0 ** k <= hi]
        if len(ticks) >= 4:
            break
    return ticks


def _seconds(x: float) -> str:
    """A time as the bars' labels and ticks show it: 3 significant digits, ms below 1 s."""
    return f"{x * 1000:.3g} ms" if x < 1.0 else f"{x:.3g} s"


def plot_times(rows: list[Row], path: str | os.PathLike) -> None:
    """Encode and decode wall-clock time per run, grouped by sequence and method.

    Log scale (the methods differ by orders of magnitude) with labelled 1-2-5
    ticks over the data's range, and every bar's value written above it.
    """
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator
    seqs = list(dict.fromkeys(r.sequence for r in rows))
    methods = list(dict.fromkeys(r.method for r in rows))
    fig, axes = _figure(2)
    width = 0.8 / max(len(methods), 1)
    for ax, attr, title in ((axes[0][0], "encode_s", "encode"), (axes[0][1], "decode_s", "decode")):
        shown: list[float] = []
        for j, method in enumerate(methods):
            colour, _, name = _style(method)
            vals = [float(np.mean([getattr(r, attr) for r in rows if r.sequence == s and r.method == method]
                                  or [np.nan])) for s in seqs]
            bars = ax.bar(np.arange(len(seqs)) + (j - (len(methods) - 1) / 2) * width, vals, width,
                          color=colour, label=name)
            ax.bar_label(bars, labels=["" if not np.isfinite(v) else _seconds(v) for v in vals],
                         fontsize=6, rotation=90, padding=2)
            shown += vals
        ax.set_xticks(np.arange(len(seqs)), seqs)
        ax.set_yscale("log")
        lo, hi = _log_limits(shown)
        ax.set_ylim(lo, hi)
        ax.yaxis.set_major_locator(FixedLocator(_log_ticks(lo, hi)))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda x, _: _seconds(x)))
        ax.yaxis.set_minor_locator(NullLocator())
        ax.set_ylabel(f"{title} time per run (mean over settings)")
        ax.set_title(f"{title} time")
        ax.grid(True, axis="y", which="major", alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(methods), 5), fontsize=7)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    save_figure(fig, path)
