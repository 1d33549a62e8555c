"""A format's option with another input is refused, never dropped (issue 16).

``--usd-prim`` belongs to a USD input, ``--gltf-mesh`` / ``--gltf-animation``
to a glTF input, ``--cache`` to a single .obj; ``--gltf-float`` /
``--gltf-meshopt`` to a GLB output; ``--weld-tolerance`` contradicts
``--no-weld``, and ``--texcoord-precision`` on an input without texture
coordinates is said to have no effect.  Before, ``--usd-prim`` with ``--cache``
(or with an OBJ sequence) and ``--cache`` with ``--sample`` were silently
ignored.  Each combination is checked on ``famc-encode`` (a usage error, exit
2, one line naming the option), on ``read_animation`` and on
``famc.encoder.encode`` (:class:`OptionError`); the combinations that make
sense are checked to still work, with the option doing what it says.
"""
from __future__ import annotations

import numpy as np
import pytest

from famc.decoder.cli import main as decode_main
from famc.decoder.formats import write_animation, write_obj, write_pc2
from famc.encoder import encode
from famc.encoder.cli import main as encode_main
from famc.encoder.errors import OptionError
from famc.encoder.formats import read_animation
from famc.encoder.samples import make_sample


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """One small animation as OBJ + PC2, an OBJ sequence and a GLB, and a stream of it."""
    d = tmp_path_factory.mktemp("opts")
    s = make_sample("rigid_parts", parts=2, resolution=4, frames=4, seed=3)
    write_obj(d / "a.obj", s.frames[0], s.faces)
    write_pc2(d / "a.pc2", s.frames)
    write_animation(d / "seq" / "%04d.obj", s.frames, s.faces)
    write_animation(d / "a.glb", s.frames, s.faces, fps=24)
    assert encode_main(["-q", "-i", str(d / "a.obj"), "--cache", str(d / "a.pc2"),
                        "-b", str(d / "a.famc"), "--segment-frames", "2"]) == 0
    return d, s


# (arguments after -i/--sample, words of the one-line message)
REFUSED = [
    ("a.obj --cache a.pc2 --usd-prim /famc/mesh", "--usd-prim '/famc/mesh' names a mesh of a USD "
                                                  "input, but '{d}/a.obj' is not a USD file"),
    ("seq --usd-prim /famc/mesh", "is not a USD file"),
    ("seq/%04d.obj --usd-prim /famc/mesh", "is not a USD file"),
    ("a.obj --usd-prim /famc/mesh", "is not a USD file"),
    ("a.glb --usd-prim /famc/mesh", "is not a USD file"),
    ("a.usda --cache a.pc2", "its frames come from its time-sampled points, so it takes no point cache"),
    ("a.usda --usd-prim /famc/mesh --cache a.pc2", "takes no point cache"),
    ("a.glb --cache a.pc2", "'{d}/a.glb' is a glTF file: its frames come from its animation"),
    ("a.glb --gltf-mesh 0 --cache a.pc2", "takes no point cache"),
    ("a.obj --cache a.pc2 --gltf-animation 0", "--gltf-animation '0' picks from a glTF input"),
    ("a.usda --gltf-mesh 0", "--gltf-mesh '0' picks from a glTF input, but '{d}/a.usda' is not a glTF"),
]


def _argv(d, text: str) -> list[str]:
    words = text.split()
    out = ["-i", str(d / words[0])]
    for flag, value in zip(words[1::2], words[2::2]):
        out += [flag, str(d / value) if flag == "--cache" else value]
    return out


@pytest.mark.parametrize("given, message", REFUSED)
def test_famc_encode_refuses_an_option_of_another_format(inputs, capsys, given, message):
    d, _ = inputs
    with pytest.raises(SystemExit) as exit_:
        encode_main([*_argv(d, given), "-b", str(d / "x.famc")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert message.format(d=d) in err
    assert not (d / "x.famc").exists()


@pytest.mark.parametrize("given, message", REFUSED)
def test_read_animation_and_encode_refuse_it_too(inputs, given, message):
    d, _ = inputs
    argv = _argv(d, given)
    keys = {"--cache": "cache", "--usd-prim": "usd_prim", "--gltf-mesh": "gltf_mesh",
            "--gltf-animation": "gltf_animation"}
    options = {keys[f]: v for f, v in zip(argv[2::2], argv[3::2])}
    with pytest.raises(OptionError, match="^" + "[^\n]*" + message.format(d=d).replace("(", r"\(")
                       .replace(")", r"\)") + "[^\n]*$"):
        read_animation(argv[1], **options)
    cache = options.pop("cache", None)
    with pytest.raises(OptionError, match=message.split(",")[0].format(d=d)):
        encode(argv[1], cache=cache, **options)


@pytest.mark.parametrize("option", ["--cache", "--usd-prim", "--gltf-mesh", "--gltf-animation"])
def test_sample_refuses_the_options_of_an_input_file(inputs, capsys, option):
    d, _ = inputs
    value = str(d / "a.pc2") if option == "--cache" else "0"
    with pytest.raises(SystemExit) as exit_:
        encode_main(["--sample", "rigid_parts", option, value, "-b", str(d / "x.famc")])
    assert exit_.value.code == 2
    assert f"{option} goes with an input file (-i); --sample makes its own animation" in \
        capsys.readouterr().err
    assert not (d / "x.famc").exists()


def test_api_pick_options_reach_the_reader_and_are_refused_with_arrays(inputs):
    d, s = inputs
    # gltf_mesh / gltf_animation choose within a glTF file: a wrong index is the reader's refusal.
    with pytest.raises(OptionError, match="--gltf-mesh 5: .*a.glb has 1 meshes"):
        encode(d / "a.glb", gltf_mesh=5)
    assert encode(d / "a.glb", gltf_mesh=0, gltf_animation=0, segment_frames=2) == \
        encode(d / "a.glb", segment_frames=2)
    with pytest.raises(OptionError, match="usd_prim picks within an input file"):
        encode(s.frames, s.faces, usd_prim="/famc/mesh")


@pytest.mark.parametrize("flag", ["--gltf-float", "--gltf-meshopt"])
@pytest.mark.parametrize("output", ["dec.pc2", "dec.usda", None])
def test_famc_decode_refuses_glb_options_without_a_glb(inputs, capsys, flag, output):
    d, _ = inputs
    argv = ["-b", str(d / "a.famc"), flag] + (["-o", str(d / output)] if output else [])
    with pytest.raises(SystemExit) as exit_:
        decode_main(argv)
    assert exit_.value.code == 2
    assert f"{flag} shapes a GLB output; give -o DEC.glb" in capsys.readouterr().err
    assert not list(d.glob("dec.*"))


def test_the_combinations_that_make_sense_still_work(inputs):
    d, s = inputs
    anim = read_animation(d / "a.obj", d / "a.pc2")
    assert np.array_equal(anim.frames, s.frames.astype(np.float32).astype(np.float64))
    assert read_animation(d / "seq").n_frames == 4
    assert decode_main(["-q", "-b", str(d / "a.famc"), "-o", str(d / "ok.glb"), "--gltf-float"]) == 0


def test_contradictory_weld_options_are_refused(inputs, capsys):
    d, _ = inputs
    with pytest.raises(SystemExit) as exit_:
        encode_main(["-i", str(d / "a.obj"), "--cache", str(d / "a.pc2"), "--no-weld",
                     "--weld-tolerance", "0.01", "-b", str(d / "x.famc")])
    assert exit_.value.code == 2
    assert "--weld-tolerance 0.01 joins vertices, but --no-weld turns welding off" in capsys.readouterr().err
    assert not (d / "x.famc").exists()


def test_texcoord_precision_without_texcoords_is_said(inputs, capsys, tmp_path):
    d, _ = inputs
    argv = ["-i", str(d / "a.obj"), "--cache", str(d / "a.pc2"), "--texcoord-precision", "0",
            "--segment-frames", "2", "-b", str(tmp_path / "x.famc")]
    assert encode_main(argv) == 0
    assert "note: --texcoord-precision has no effect: " in capsys.readouterr().err
    assert encode_main(["-q", *argv]) == 0
    assert capsys.readouterr().err == ""
