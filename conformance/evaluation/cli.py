"""``famc-eval``: rate-distortion of famc against its peers, plots, a rate-ratio table, pictures.

    famc-eval -i chicken.obj --cache chicken.pc2 [-i ... --cache ...] --out DIR
              [--methods famc kmeans dct pca draco] [--qp 24 30 36 42] [--pca-qp ...]
              [--draco-bits 8 10 12 14] [--surface N] [--pictures] [--pictures-qp 30]

Writes ``DIR/results.csv`` (a row per run), ``DIR/results.md`` (rate-ratio
table at equal KG error, then every run), ``DIR/rd-kg.png``,
``DIR/rd-rmse.png`` and ``DIR/times.png``; a method that cannot run here
(Draco without DracoPy) is announced by a warning at the start and named in
results.md and the summary; with ``--pictures``, per sequence
the segmentation, the per-vertex error heat map and the error per frame of
famc at ``--pictures-qp`` (``--pictures-only`` skips the sweep).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

METHOD_NAMES = ("famc", "kmeans", "dct", "pca", "draco")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="famc-eval", description=__doc__.split("\n")[0].split(": ", 1)[1])
    p.add_argument("-i", "--input", action="append", required=True,
                   help="an animation: OBJ (frame 1 + connectivity, with --cache), an OBJ pattern or "
                        "directory; repeat for several sequences")
    p.add_argument("--cache", action="append", default=[],
                   help="PC2/MDD point cache of the preceding -i (give one per -i, or none at all)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--methods", nargs="+", default=list(METHOD_NAMES), choices=METHOD_NAMES,
                   help="methods to run (default: all; Draco is skipped without DracoPy)")
    p.add_argument("--qp", type=int, nargs="+", help="qp sweep of famc, kmeans and dct (default 24 30 36 42)")
    p.add_argument("--pca-qp", type=int, nargs="+", help="qp sweep of the PCA coder (default 30 36 42 48)")
    p.add_argument("--draco-bits", type=int, nargs="+", help="Draco quantisation bits (default 8 10 12 14)")
    p.add_argument("--pictures", action="store_true", help="also write the pictures of each sequence")
    p.add_argument("--pictures-only", action="store_true", help="only the pictures, no sweep")
    p.add_argument("--pictures-qp", type=int, default=30, help="qp of the pictures' famc run (default 30)")
    p.add_argument("--surface", type=int, default=0, metavar="N",
                   help="also measure the surface distance (Hausdorff, RMS) on N evenly spaced frames")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    from famc.bitstream.tool import add_version
    return add_version(p)


def _sequences(args: argparse.Namespace):
    from famc.conformance.evaluation.sweep import Sequence
    from famc.encoder.errors import InputError
    from famc.encoder.formats import read_animation
    if args.cache and len(args.cache) != len(args.input):
        raise InputError(f"{len(args.input)} -i inputs but {len(args.cache)} --cache files: give "
                         "one --cache per -i, or none")
    caches = args.cache or [None] * len(args.input)
    seqs = []
    for inp, cache in zip(args.input, caches):
        anim = read_animation(inp, cache)
        name = Path(inp.rstrip("/")).stem.replace("%", "")
        seqs.append(Sequence(name, anim.frames, anim.faces))
    return seqs


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from famc.bitstream.tool import run
    return run("famc-eval", lambda: _evaluate(args))


def _evaluate(args: argparse.Namespace) -> int:
    from famc.encoder.errors import OptionError
    out = Path(args.out)
    for flag, values, lo, hi in (("--qp", args.qp, 0, 60), ("--pca-qp", args.pca_qp, 0, 60),
                                 ("--pictures-qp", [args.pictures_qp], 0, 60),
                                 ("--draco-bits", args.draco_bits, 1, 30),
                                 ("--surface", [args.surface], 0, 1 << 16)):
        bad = [v for v in values or [] if not lo <= v <= hi]
        if bad:
            raise OptionError(f"{flag} values must be in {lo}..{hi}, got {bad}")
    from famc.conformance.evaluation.sweep import unavailable
    # Said first, before minutes of work, and again in results.md and the summary.
    missing = {} if args.pictures_only else unavailable(list(args.methods))
    if missing and set(args.methods) <= set(missing):
        raise OptionError(f"none of the methods asked for can run here: {'; '.join(missing.values())}")
    for note in missing.values():
        print(f"famc-eval: WARNING: {note}", file=sys.stderr)
    seqs = _sequences(args)
    out.mkdir(parents=True, exist_ok=True)
    if not args.pictures_only:
        _run_sweep(args, seqs, out, missing)
    if args.pictures or args.pictures_only:
        from famc.conformance.evaluation.pictures import make_pictures
        for s in seqs:
            for path in make_pictures(s.name, s.frames, s.faces, args.pictures_qp, out):
                print(f"famc-eval: wrote {path}", file=sys.stderr)
    return 0


def _run_sweep(args: argparse.Namespace, seqs: list, out: Path, missing: dict[str, str]) -> None:
    from famc.conformance.evaluation.plots import plot_rd, plot_times
    from famc.conformance.evaluation.sweep import sweep, write_csv, write_markdown
    settings = {}
    if args.qp:
        settings.update(famc=args.qp, kmeans=args.qp, dct=args.qp)
    if args.pca_qp:
        settings["pca"] = args.pca_qp
    if args.draco_bits:
        settings["draco"] = args.draco_bits
    methods = [m for m in args.methods if m not in missing]
    rows = sweep(seqs, methods, settings, progress=not args.quiet, surface_frames=args.surface)
    write_csv(rows, out / "results.csv")
    text = write_markdown(rows, out / "results.md", missing=missing)
    plot_rd(rows, out / "rd-kg.png", "kg")
    plot_rd(rows, out / "rd-rmse.png", "rmse_rel")
    plot_times(rows, out / "times.png")
    print(text.split("\n\n| sequence | method")[0], file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
