"""``famc-encode``: animation in, famc bitstream out (MPEG reference-software style options)."""
from __future__ import annotations

import argparse
import os
import sys
import time

#: Exit status of a rate control that missed its target within 5 % (--target-kg/--target-rmse):
#: the stream closest to the target is written all the same (0, 1, 2, 130: famc.bitstream.tool).
EXIT_TARGET_MISSED = 3


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="famc-encode", description="Encode an animated mesh into a famc bitstream.",
        epilog="--qp is the one quality knob (0..60, default 30: visually lossless); each +6 halves "
               "the residual quantiser step. The options below it override what --qp derives. "
               "Timing: the stream records the input's frame rate (MDD frame times; 25/sampleRate "
               "for a PC2 whose sampleRate is not 1) or --fps; when nothing gives one it records "
               "none and every output plays at 25 fps. A start frame (PC2 startFrame, a first MDD "
               "time) is not kept: decoded frames are numbered from 0. "
               "Exit status: 0 success; 1 a data error (also a --target-kg/--target-rmse coarser than "
               "qp 0 reaches: nothing written); 2 a usage error; 3 --target-kg/--target-rmse not met "
               "within 5 % (the stream closest to the target is written and one line says what it "
               "reached and what to give instead); 130/143 interrupted.")
    src = p.add_argument_group("input")
    src.add_argument("-i", "--input", help="OBJ (frame 1 + connectivity), an OBJ sequence "
                     "('frames/%%04d.obj'), a directory of OBJ files, a USD file (.usd/.usda/.usdc/.usdz, "
                     "needs famc[usd]) or a glTF .glb/.gltf (morph-target and skinned animations, "
                     "sampled at their keys or --fps)")
    src.add_argument("--cache", help="PC2 or MDD point cache holding every frame")
    src.add_argument("--usd-prim", metavar="PATH", help="USD input: the UsdGeomMesh to encode, e.g. "
                     "/Root/body (default: the first mesh of the stage)")
    src.add_argument("--sample", help="encode a built-in procedural animation instead of a file "
                     "(articulated_chain, rigid_parts, affine_parts, elastic_wave, components, single_triangle)")
    src.add_argument("--fps", type=float, help="frames per second of the animation, recorded in the stream "
                     "(0.001..1e6, kept to 1/1000); replaces the input's own timing, which is then not "
                     "read. Default: the input's (MDD frame times, a PC2 sampleRate other than 1), "
                     "else 25")
    src.add_argument("--gltf-mesh", metavar="NAME|INDEX",
                     help="glTF input: the mesh to encode (default: the first)")
    src.add_argument("--gltf-animation", metavar="NAME|INDEX",
                     help="glTF input: the animation to sample (default: the first)")
    p.add_argument("-b", "--bitstream", help="output famc bitstream ('-' for standard output)")
    p.add_argument("-o", "--output", help="also write the reconstruction (the decoder's output, as "
                   "famc-decode -o writes it) to REC.pc2, REC.mdd or REC.usdc (.usda; needs famc[usd]); for "
                   "OBJ or glTF decode the stream")
    p.add_argument("--qp", type=int, help="quality: higher means higher quality and more bits")
    p.add_argument("--segment-frames", type=int, help="frames per independently decodable segment (default 64)")
    target = p.add_mutually_exclusive_group()
    target.add_argument("--target-kg", type=float, help="rate control: choose the setting for this KG error "
                        "(%%), met within 5 %% or exit status 3 (the closest stream is written); with "
                        "--effort or explicit quantisers --qp is where the search starts")
    target.add_argument("--target-rmse", type=float,
                        help="rate control: choose the setting for this RMSE relative to the bbox "
                             "diagonal (as --target-kg: within 5 %% or exit 3)")
    p.add_argument("--effort", type=int, choices=(0, 1, 2),
                   help="parameter search: 0 (default) = the fixed rules of --qp; 1 = choose the "
                        "segmentation bound per sequence, candidates coded on a few segments and "
                        "compared at equal quality (0-4 %% fewer bits on the test animations, two to "
                        "three times the encode time); 2 = a wider, slower search of the bound, the first-frame "
                        "grid and the residual step on every frame")
    p.add_argument("--jobs", type=int, metavar="N",
                   help="encode on N cores (segments in worker processes, the segmentation's error "
                        "rows in threads); the stream is the same for every N. Default: the cores "
                        "available to the process; 1 inside a famc-batch worker")
    p.add_argument("-c", "--config", help="configuration file of 'key = value' lines")
    p.add_argument("--list-config", action="store_true",
                   help="print every key a configuration file takes (type, range, default, meaning) and exit")
    p.add_argument("--md5", action="store_true", help="print the MD5 of the reconstruction")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary")
    fine = p.add_argument_group("finer controls (derived from --qp unless given)")
    fine.add_argument("--max-error", type=float, help="segmentation bound, RMS relative to the bbox diagonal")
    fine.add_argument("--position-bits", type=int, help="first-frame grid: 2^bits steps over the bbox")
    fine.add_argument("--weight-bits", type=int, help="skinning weight precision (0: partition only)")
    fine.add_argument("--max-influences", type=int, help="parts blended per vertex")
    fine.add_argument("--linear-bits", type=int, help="precision of the transforms' linear part")
    fine.add_argument("--translation-bits", type=int, help="precision of the translations, in grid steps")
    fine.add_argument("--residual-qstep", type=int, help="residual quantiser step in 1/16 grid steps")
    fine.add_argument("--transform-lambda", type=float,
                      help="λ/Δ² of the transforms' rate-distortion quantiser (0: plain rounding)")
    fine.add_argument("--no-refit", action="store_true",
                      help="keep the per-part transform fits (no joint refit to the skinned prediction)")
    fine.add_argument("--no-rdoq", action="store_true",
                      help="dead-zone quantiser instead of rate-distortion optimised residual levels")
    fine.add_argument("--keep-face-order", action="store_true",
                      help="code the faces in input order and rotation (default: reordered, cheaper)")
    fine.add_argument("--weld-tolerance", type=float,
                      help="code vertices this close in every frame once (input units; default 0: "
                           "only vertices equal in every frame, such as UV-seam copies)")
    fine.add_argument("--no-weld", action="store_true",
                      help="code every vertex, even copies that coincide in every frame")
    fine.add_argument("--output-vertex-order", action="store_true",
                      help="with welded copies, code the vertices in the input's order (default: "
                           "along the surface, vertex_order_flag 1, or the input's order where that "
                           "is cheaper); the output order is the input's either way")
    fine.add_argument("--texcoord-precision", type=float,
                      help="largest texture coordinate error (default 1e-4; 0: lossless, binary32 exact)")
    fine.add_argument("--no-crc", action="store_true", help="leave out the unit CRCs")
    fine.add_argument("--no-hash", action="store_true", help="leave out the decoded-output MD5 units")
    from famc.bitstream.tool import add_version
    return add_version(p)


def _read_input(args: argparse.Namespace, stream: bool = False):
    """``(frames, faces, fps, source, surface, start frame)`` of the input, ``--fps`` applied.

    With ``stream``, a PC2/MDD cache stays on disk (a frame source the encoder
    reads a block at a time, issue 15 item 3).
    """
    if args.sample:
        from famc.encoder.samples import make_sample
        s = make_sample(args.sample)
        return s.frames, s.faces, args.fps, f"sample {args.sample}", None, 0.0
    from famc.encoder.formats import open_animation, read_animation
    anim = (open_animation if stream else read_animation)(
        args.input, args.cache, fps=args.fps, check_timing=True, usd_prim=args.usd_prim,
        gltf_mesh=args.gltf_mesh, gltf_animation=args.gltf_animation)
    return anim.frames, anim.faces, anim.fps, args.input, anim.surface, anim.start_frame


def timing_line(fps: float | None, given: bool, start_frame: float) -> str:
    """The summary's line on the frame rate the stream records and where it comes from."""
    from famc.encoder.formats.timing import DEFAULT_FPS
    if fps is None:
        line = (f"timing: {DEFAULT_FPS:g} fps assumed (the input records no frame rate; the stream "
                "records none, --fps sets one)")
    else:
        line = f"timing: {round(fps * 1000) / 1000:g} fps ({'--fps' if given else 'from the input'})"
    if start_frame:
        line += (f"; the input starts at frame {start_frame:g}, which the stream does not keep "
                 "(decoded frames are numbered from 0)")
    return line


def _config(args: argparse.Namespace):
    from famc.encoder.config import from_options
    return from_options(args.config, qp=args.qp, segment_frames=args.segment_frames,
                        max_error=args.max_error, position_bits=args.position_bits,
                        weight_bits=args.weight_bits, max_influences=args.max_influences,
                        linear_bits=args.linear_bits, translation_bits=args.translation_bits,
                        residual_qstep=args.residual_qstep, effort=args.effort,
                        rdoq=False if args.no_rdoq else None, transform_lambda=args.transform_lambda,
                        refit_transforms=False if args.no_refit else None,
                        keep_face_order=True if args.keep_face_order else None,
                        weld=False if args.no_weld else None, weld_tolerance=args.weld_tolerance,
                        vertex_order=False if args.output_vertex_order else None,
                        texcoord_precision=args.texcoord_precision,
                        crc=False if args.no_crc else None, hashes=False if args.no_hash else None,
                        jobs=args.jobs)


def summary(result, original, seconds: float) -> str:
    """The encoder's report: sizes per unit type and per coded component, the rates and the
    distortion against the ``original`` frames (BRIEF §4); :meth:`famc.encoder.api.Encoded.summary`."""
    from famc.encoder.api import measured
    return measured(result, original, seconds).summary()


def _inputs(args: argparse.Namespace) -> list[str]:
    """Every file the encode reads (the frames of a sequence one by one), for the output check."""
    from famc.encoder.formats.sequence import is_pattern, sequence_files
    files = [args.cache, args.config]
    if args.input and (is_pattern(args.input) or os.path.isdir(args.input)):
        files += sequence_files(args.input)
    else:
        files.append(args.input)
    if args.input and args.input.lower().endswith(".gltf"):
        from famc.encoder.formats.gltf_container import buffer_files
        files += buffer_files(args.input)          # its .bin files are inputs too
    return [f for f in files if f]


def _encode(args: argparse.Namespace) -> int:
    from famc.bitstream.fileio import STDIO, atomic_write, check_paths
    if args.output is not None:
        from famc.encoder.formats.reconstruction import check_reconstruction_name
        check_reconstruction_name(args.output)
    if args.fps is not None:
        from famc.encoder.formats.timing import check_fps
        check_fps(args.fps, "--fps")
    check_paths([args.bitstream, args.output], _inputs(args))
    cfg = _config(args)
    targeted = args.target_kg is not None or args.target_rmse is not None
    # A plain encode streams the point cache and writes -o REC.pc2/.mdd segment by segment;
    # rate control and the parameter search (several encodes of the frames) read it into memory.
    from famc.encoder.formats.reconstruction import streams_reconstruction
    stream_out = args.output is not None and not targeted and streams_reconstruction(args.output)
    stream = not targeted and cfg.effort == 0 and (args.output is None or stream_out)
    frames, faces, fps, source, surface, start_frame = _read_input(args, stream)
    if args.texcoord_precision is not None and not (surface is not None and surface.has_texcoords) \
            and not args.quiet:
        print(f"famc-encode: note: --texcoord-precision has no effect: {source} has no texture "
              "coordinates", file=sys.stderr)
    from famc.encoder.pipeline import encode_animation
    start = time.perf_counter()
    if targeted:
        from famc.encoder.ratecontrol import encode_to_target
        kind, goal = ("kg", args.target_kg) if args.target_kg is not None else ("rmse", args.target_rmse)
        from famc.encoder.ratecontrol import TargetMissed
        try:
            result, reached = encode_to_target(frames, faces, cfg, kind=kind, target=goal, fps=fps,
                                               surface=surface, progress=not args.quiet)
        except TargetMissed as missed:      # the closest stream is written; exit 3 says it missed
            result, reached, status = missed.result, missed.reached, missed
        else:
            status = None
        if not args.quiet and status is None:
            print(f"rate control: {kind} target {goal:g}, reached {reached:.4g} at qp {result.config.qp}",
                  file=sys.stderr)
    elif stream_out:
        result = _encode_writing(args.output, frames, faces, cfg, fps, surface, not args.quiet)
    else:
        result = encode_animation(frames, faces, cfg, fps=fps, progress=not args.quiet, surface=surface)
    seconds = time.perf_counter() - start
    with atomic_write(args.bitstream) as f:
        f.write(result.data)
    if args.output is not None and not stream_out:
        from famc.encoder.formats.reconstruction import stream_frame_rate, write_reconstruction
        write_reconstruction(args.output, result.reconstruction, stream_frame_rate(result.data),
                             result.data)
    if not args.quiet:
        print(f"{source} -> {'standard output' if args.bitstream == STDIO else args.bitstream}"
              + (f", reconstruction -> {args.output}" if args.output is not None else ""),
              file=sys.stderr)
        print(summary(result, frames, seconds), file=sys.stderr)
        print(timing_line(fps, args.fps is not None, start_frame), file=sys.stderr)
    if args.md5:
        # The stream itself may be on standard output: the MD5 line goes to stderr then.
        print(f"MD5 {result.md5}", file=sys.stderr if args.bitstream == STDIO else sys.stdout)
    if targeted and status is not None:
        print(f"famc-encode: target missed: {status}", file=sys.stderr)
        return EXIT_TARGET_MISSED
    return 0


def _encode_writing(output: str, frames, faces, cfg, fps: float | None, surface, progress: bool):
    """A plain encode whose reconstruction goes to ``output`` (.pc2/.mdd) segment by segment
    (issue 15, item 3): the same file as writing the whole reconstruction after it."""
    from famc.encoder.formats.reconstruction import ReconstructionWriter, stream_frame_rate
    from famc.encoder.pipeline import encode_animation, recorded_frame_rate
    rate = recorded_frame_rate(fps)
    with ReconstructionWriter(output, len(frames), rate) as rec:
        result = encode_animation(frames, faces, cfg, fps=fps, progress=progress, surface=surface,
                                  on_segment=rec.add)
        if stream_frame_rate(result.data) != rate:     # the MDD frame times were written from it
            raise AssertionError(f"the stream records {stream_frame_rate(result.data)} fps, not {rate}")
    return result


def _usage_error(args: argparse.Namespace) -> str | None:
    """Why the options do not go together (an option that would be dropped), or ``None``."""
    if bool(args.input) == bool(args.sample) or not args.bitstream:
        return "give one input (-i, or --sample) and an output bitstream (-b)"
    if args.no_weld and args.weld_tolerance:
        return (f"--weld-tolerance {args.weld_tolerance:g} joins vertices, but --no-weld turns "
                "welding off; give one of the two")
    if args.sample:
        given = [opt for opt, value in (("--cache", args.cache), ("--usd-prim", args.usd_prim),
                                        ("--gltf-mesh", args.gltf_mesh),
                                        ("--gltf-animation", args.gltf_animation)) if value is not None]
        return (f"{' and '.join(given)} go{'es' if len(given) == 1 else ''} with an input file (-i); "
                "--sample makes its own animation") if given else None
    # A format's option with another input (--usd-prim with an OBJ, --cache with a USD...):
    # the check read_animation makes for the API too.
    from famc.encoder.errors import OptionError
    from famc.encoder.formats import check_input_options
    try:
        check_input_options(args.input, args.cache, args.usd_prim, args.gltf_mesh, args.gltf_animation)
    except OptionError as exc:
        return str(exc)
    return None


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.list_config:
        from famc.encoder.config import option_lines
        print("\n".join(option_lines()))
        return 0
    problem = _usage_error(args)
    if problem:
        parser.error(problem)
    from famc.bitstream.tool import run
    return run("famc-encode", lambda: _encode(args))


if __name__ == "__main__":
    sys.exit(main())
