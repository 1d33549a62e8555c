"""Issue 12, input side: the encoder's readers under hostile files.

Random and mutated OBJ files, OBJ sequences (printf pattern and directory),
OBJ + PC2, OBJ + MDD and ``-c`` config files are fed to
:func:`famc.encoder.formats.read_animation` and
:func:`famc.encoder.config.from_options`.  Every outcome must be a valid
animation (configuration) or a :class:`FamcError` whose message is one line
and names the file; never another exception, and never an allocation out of
proportion to the file (a header claiming 2^31 frames must be compared with
the file size first).  The deterministic tests below pin each bug the fuzzing
found, and the operating system's refusals (ENAMETOOLONG, ELOOP, EISDIR,
EACCES, FIFOs, devices).
"""
from __future__ import annotations

import os
import struct
import tracemalloc
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from famc.bitstream.errors import FamcError
from famc.encoder.config import EncoderConfig, check, from_options
from famc.encoder.errors import InputError, OptionError
from famc.encoder.formats import Animation, read_animation, validate_animation

F32_MAX = float(np.finfo(np.float32).max)
TETRA_OBJ = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
CONFIG = (b"# encoder settings\nqp = 30\nsegment_frames = 8\nmax_error = 0.002\ncrc = yes\n"
          b"criterion = paper\ndeadzone = 0.6\n")
# FAMC_FUZZ_EXAMPLES=5000 for a deeper run than CI's few seconds.
FUZZ = settings(max_examples=int(os.environ.get("FAMC_FUZZ_EXAMPLES", 120)), deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

# What a hostile or broken file may hold: numbers beyond binary32 or int32/int64, special
# floats, Python-only number syntax, line breaks of every kind, invalid UTF-8, long runs,
# faces with 2 or 4 corners, slash forms, out-of-range and negative indices.
NASTY = [
    b"1e300", b"-1e300", b"1e39", b"-3.5e38", b"3.4028235e38", b"-0", b"-0.0", b"nan", b"-nan",
    b"inf", b"-inf", b"infinity", b"1e-320", b"0x10", b"1_0", b"+1", b"-1", b"0", b"-5",
    b"2147483648", b"-2147483649", b"9223372036854775808", b"9", b"\x00", b"\xff\xfe\xfd",
    b"\xc3\x28", b"\xed\xa0\x80", b"\r", b"\n", b"\r\n", b"\x0b", b"\x0c", b"\x1c", b"\xc2\x85",
    b"\xe2\x80\xa8", b"/", b"//", b"1/2/3", b"1//", b"/1", b" ", b"f 1 2\n",
    b"f 1 2 3 4\n", b"f 1/1/1 2//2 3/3\n", b"f -1 -2 -3\n", b"f 0 1 2\n", b"f 1 2 99\n",
    b"f 1 1 1\n", b"v\n", b"f\n", b"v 1e39 0 0\n", b"v nan 0 0\n", b"v 1 2\n", b"#", b"=",
    b"qp = ", b"qp = 1e400\n", b"qp = True\n", b"max_error = nan\n", b"deadzone = inf\n",
    b"criterion = \xff\n", b"1 ", b"v 1 1 1", b"\nv 0 0 0", b"\nf 1 2 3",
]


def _op():
    """One mutation: (kind, where in 0..1, length, bytes); "repeat" inserts 100·length copies."""
    return st.tuples(st.sampled_from(["insert", "replace", "delete", "flip", "truncate", "repeat"]),
                     st.floats(0, 1), st.integers(0, 40),
                     st.sampled_from(NASTY) | st.binary(min_size=1, max_size=12))


def mutate(data: bytes, ops: list[tuple[str, float, int, bytes]]) -> bytes:
    """``data`` after each mutation in turn (positions relative to the current length)."""
    b = bytearray(data)
    for kind, where, length, token in ops:
        at = int(where * len(b))
        if kind == "insert":
            b[at:at] = token
        elif kind == "replace":
            b[at:at + length] = token
        elif kind == "delete":
            del b[at:at + length]
        elif kind == "flip" and b:
            b[min(at, len(b) - 1)] ^= token[0] or 0xFF
        elif kind == "truncate":
            del b[at:]
        elif kind == "repeat":          # very long lines, huge numbers, long runs of lines
            b[at:at] = token * (100 * length)
    return bytes(b)


def mutated(base: bytes):
    """A strategy: ``base`` mutated a few times, or (rarely) random bytes."""
    return (st.lists(_op(), max_size=5).map(lambda ops: mutate(base, ops))
            | st.binary(max_size=200))


def _peak_limit(nbytes: int) -> int:
    """Memory a reader may use for ``nbytes`` of input: a constant plus a fixed multiple."""
    return 16 * 2**20 + 200 * nbytes


def run_reader(call: Callable[[], object], names: list[str], nbytes: int) -> object | None:
    """Run ``call``: return its result, or ``None`` after a well-formed :class:`FamcError`.

    Anything else propagates (a failure).  The peak of numpy's and Python's
    allocations during the call is bounded by the input's size.
    """
    tracemalloc.start()
    try:
        result = call()
        error = None
    except FamcError as exc:
        result, error = None, exc
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak <= _peak_limit(nbytes), f"peak allocation {peak} bytes for {nbytes} bytes of input"
    if error is not None:
        message = str(error)
        assert "\n" not in message and "\r" not in message, repr(message)
        assert any(n in message for n in names), f"no file named in {message!r}"
    return result


def assert_valid(anim: Animation) -> None:
    """What the encoder may rely on in an animation a reader returned."""
    assert isinstance(anim, Animation)
    f = anim.frames
    assert f.dtype == np.float64 and f.ndim == 3 and f.shape[2] == 3 and f.size > 0
    with np.errstate(over="ignore"):
        assert np.isfinite(f.astype(np.float32)).all(), "a position binary32 cannot hold"
    assert anim.faces.dtype == np.int64 and anim.faces.ndim == 2 and anim.faces.shape[1] == 3
    assert len(anim.faces) and anim.faces.min() >= 0 and anim.faces.max() < f.shape[1]
    assert anim.fps is None or (np.isfinite(anim.fps) and 1e-3 <= anim.fps <= 1e6)


def _total_size(*paths: Path) -> int:
    return sum(p.stat().st_size for p in paths if p.is_file())


# ---------------------------------------------------------------- fuzzing


@FUZZ
@given(data=mutated(TETRA_OBJ))
def test_fuzz_single_obj(tmp_path, data):
    path = tmp_path / "m.obj"
    path.write_bytes(data)
    anim = run_reader(lambda: read_animation(path), [str(path)], len(data))
    if anim is not None:
        assert_valid(anim) 
        assert anim.n_frames == 1


@FUZZ
@given(files=st.lists(mutated(TETRA_OBJ) | st.just(TETRA_OBJ), min_size=1, max_size=4),
       as_pattern=st.booleans())
def test_fuzz_obj_sequence(tmp_path_factory, files, as_pattern):
    folder = tmp_path_factory.mktemp("seq")
    paths = [folder / f"f{k + 1:03d}.obj" for k in range(len(files))]
    for p, data in zip(paths, files):
        p.write_bytes(data)
    source = str(folder / "f%03d.obj") if as_pattern else str(folder)
    anim = run_reader(lambda: read_animation(source), [source] + [str(p) for p in paths],
                      _total_size(*paths))
    if anim is not None:
        assert_valid(anim)
        assert anim.n_frames == len(files)


COUNTS = st.sampled_from([4, 4, 4, 1, 2, 0, -1, -4, 2**31 - 1, -2**31, 2**30, 2**28 + 1,
                          357913942]) | st.integers(-2**31, 2**31 - 1)
# Any float32 bit pattern: NaN, infinities and subnormals included.
FLOAT32_WORDS = st.lists(st.integers(0, 2**32 - 1), max_size=60)


def _floats(words: list[int], order: str) -> bytes:
    return np.array(words, dtype=np.uint32).view(np.float32).astype(order + "f4").tobytes()


@st.composite
def pc2_files(draw) -> bytes:
    """A PC2 file whose header fields, payload and bytes may each be wrong."""
    points, samples = draw(COUNTS), draw(COUNTS)
    magic = draw(st.sampled_from([b"POINTCACHE2\0", b"POINTCACHE2\0", b"POINTCACHE3\0", b"\0" * 12]))
    version = draw(st.sampled_from([1, 1, 1, 0, 2, -1]))
    start, rate = draw(st.sampled_from([(0.0, 1.0), (float("nan"), float("inf")), (-1e30, 0.0)]))
    consistent = 0 < points * samples <= 60 and draw(st.booleans())
    if consistent:
        payload = draw(st.lists(st.integers(0, 2**32 - 1), min_size=3 * points * samples,
                                max_size=3 * points * samples))
    else:
        payload = draw(FLOAT32_WORDS)
    data = (struct.pack("<12siiffi", magic, version, points,
                        start, rate, samples) + _floats(payload, "<"))
    return draw(st.just(data) | st.lists(_op(), max_size=2).map(lambda ops: mutate(data, ops)))


@st.composite
def mdd_files(draw) -> bytes:
    """An MDD file (big endian, maybe a rest pose, maybe little endian) that may be wrong."""
    count, points = draw(COUNTS), draw(COUNTS)
    order = draw(st.sampled_from([">", ">", "<"]))
    small = 0 < count <= 20 and 0 < points * count <= 60
    if small and draw(st.booleans()):
        times = draw(st.sampled_from([list(np.arange(count) / 25.0), [1e38] * count,
                                      list(np.arange(count) * 1e-30), [float("nan")] * count,
                                      list(np.arange(count) * 3e37)]))
        extra = draw(st.sampled_from([0, 0, 1]))
        words = draw(st.lists(st.integers(0, 2**32 - 1), min_size=3 * points * (count + extra),
                              max_size=3 * points * (count + extra)))
        body = np.array(times, order + "f4").tobytes() + _floats(words, order)
    else:
        body = _floats(draw(FLOAT32_WORDS), order)
    data = struct.pack(order + "ii", count, points) + body
    return draw(st.just(data) | st.lists(_op(), max_size=2).map(lambda ops: mutate(data, ops)))


@FUZZ
@given(cache=pc2_files() | mutated(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, 4, 0, 1, 2)
                                   + bytes(96)),
       mesh=st.just(TETRA_OBJ) | mutated(TETRA_OBJ))
def test_fuzz_obj_plus_pc2(tmp_path, cache, mesh):
    obj, pc2 = tmp_path / "m.obj", tmp_path / "a.pc2"
    obj.write_bytes(mesh)
    pc2.write_bytes(cache)
    anim = run_reader(lambda: read_animation(obj, pc2), [str(obj), str(pc2)], _total_size(obj, pc2))
    if anim is not None:
        assert_valid(anim)


@FUZZ
@given(cache=mdd_files(), mesh=st.just(TETRA_OBJ) | mutated(TETRA_OBJ))
def test_fuzz_obj_plus_mdd(tmp_path, cache, mesh):
    obj, mdd = tmp_path / "m.obj", tmp_path / "a.mdd"
    obj.write_bytes(mesh)
    mdd.write_bytes(cache)
    anim = run_reader(lambda: read_animation(obj, mdd), [str(obj), str(mdd)], _total_size(obj, mdd))
    if anim is not None:
        assert_valid(anim)


@FUZZ
@given(data=mutated(CONFIG) | st.text(max_size=80).map(str.encode))
def test_fuzz_config_file(tmp_path, data):
    path = tmp_path / "enc.cfg"
    path.write_bytes(data)
    cfg = run_reader(lambda: from_options(path), [str(path)], len(data))
    if cfg is not None:
        assert isinstance(cfg, EncoderConfig)
        check(cfg)
        cfg.resolved(diagonal_steps=1000.0)


# ---------------------------------------------------------------- the operating system's refusals


def _obj(tmp_path: Path, name: str = "m.obj", data: bytes = TETRA_OBJ) -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


def _pc2(points: int = 4, samples: int = 2, payload: bytes | None = None) -> bytes:
    body = bytes(12 * points * samples) if payload is None else payload
    return struct.pack("<12siiffi", b"POINTCACHE2\0", 1, points, 0.0, 1.0, samples) + body


# Each reader, given the path under test: the mesh, a cache, a sequence frame, the config.
READERS = {
    "obj": lambda p, tmp: read_animation(p),
    "pc2": lambda p, tmp: read_animation(_obj(tmp), p),
    "mdd": lambda p, tmp: read_animation(_obj(tmp), p),
    "mesh_with_cache": lambda p, tmp: read_animation(p, _write(tmp / "a.pc2", _pc2())),
    "config": lambda p, tmp: from_options(p),
}
SUFFIX = {"obj": ".obj", "pc2": ".pc2", "mdd": ".mdd", "mesh_with_cache": ".obj", "config": ".cfg"}


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _refused(reader: str, path: Path | str, tmp_path: Path, match: str) -> str:
    """The one-line message with which ``reader`` refuses ``path``, checked to name it."""
    error = OptionError if reader == "config" else InputError
    with pytest.raises(error, match=match) as info:
        READERS[reader](path, tmp_path)
    message = str(info.value)
    assert "\n" not in message and os.fsdecode(path) in message
    return message


@pytest.mark.parametrize("reader", READERS)
def test_name_too_long(tmp_path, reader):
    _refused(reader, tmp_path / ("x" * 300 + SUFFIX[reader]), tmp_path, "too long")


@pytest.mark.parametrize("reader", READERS)
def test_symlink_loop(tmp_path, reader):
    a, b = tmp_path / ("a" + SUFFIX[reader]), tmp_path / ("b" + SUFFIX[reader])
    a.symlink_to(b)
    b.symlink_to(a)
    _refused(reader, a, tmp_path, "symbolic links")


@pytest.mark.parametrize("reader", ["pc2", "mdd", "config"])
def test_directory(tmp_path, reader):
    (tmp_path / ("d" + SUFFIX[reader])).mkdir()
    _refused(reader, tmp_path / ("d" + SUFFIX[reader]), tmp_path, "is a directory")


@pytest.mark.parametrize("reader", READERS)
def test_path_through_a_file(tmp_path, reader):
    _refused(reader, _obj(tmp_path, "plain") / ("x" + SUFFIX[reader]), tmp_path, "Not a directory")


@pytest.mark.parametrize("reader", READERS)
def test_permission_denied(tmp_path, reader, monkeypatch):
    # As root chmod 000 does not deny, so the refusal is simulated at the one open.
    import famc.encoder.formats.files as files
    path = _write(tmp_path / ("locked" + SUFFIX[reader]), b"")
    real = files.os.open

    def denied(name, flags, *args):
        if name == str(path):
            raise PermissionError(13, "Permission denied", name)
        return real(name, flags, *args)

    monkeypatch.setattr(files.os, "open", denied)
    _refused(reader, path, tmp_path, "cannot be read: Permission denied")


@pytest.mark.parametrize("reader", READERS)
def test_read_error_inside_the_file(tmp_path, reader, monkeypatch):
    import io

    import famc.encoder.formats.files as files
    path = _write(tmp_path / ("bad_sector" + SUFFIX[reader]), _pc2() if reader in ("pc2",) else b"x")
    real = files.os.fdopen

    class Failing(io.FileIO):
        def readinto(self, b):
            raise OSError(5, "Input/output error")

        def read(self, n=-1):
            raise OSError(5, "Input/output error")

        readall = read

    def fdopen(fd, mode):
        return Failing(fd, "rb") if os.fstat(fd).st_ino == path.stat().st_ino else real(fd, mode)

    monkeypatch.setattr(files.os, "fdopen", fdopen)
    _refused(reader, path, tmp_path, "Input/output error")


@pytest.mark.parametrize("reader", READERS)
def test_fifo_is_refused_without_blocking(tmp_path, reader):
    fifo = tmp_path / ("pipe" + SUFFIX[reader])
    os.mkfifo(fifo)           # no writer: an open() for reading would wait for ever
    _refused(reader, fifo, tmp_path, r"is a FIFO \(named pipe\), expected")


@pytest.mark.parametrize("reader", READERS)
def test_endless_device_is_refused(tmp_path, reader):
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    zero = tmp_path / ("zero" + SUFFIX[reader])
    zero.symlink_to("/dev/zero")    # reading it would never end
    _refused(reader, zero, tmp_path, "is a character device")


@pytest.mark.parametrize("reader", READERS)
def test_nul_byte_in_the_name(tmp_path, reader):
    error = OptionError if reader == "config" else InputError
    with pytest.raises(error, match="NUL byte"):
        READERS[reader](str(tmp_path / "a\0b") + SUFFIX[reader], tmp_path)


def test_sequence_directory_errors(tmp_path):
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    with pytest.raises(InputError, match="symbolic links"):
        read_animation(str(loop / "%d.obj"))
    folder = tmp_path / "frames"
    folder.mkdir()
    _obj(folder, "1.obj")
    os.mkfifo(folder / "2.obj")   # was skipped silently: a one-frame animation, rc 0
    for source in (str(folder), str(folder / "%d.obj")):
        with pytest.raises(InputError, match=r"2\.obj: is a FIFO"):
            read_animation(source)


def test_a_line_break_in_a_file_name_stays_on_one_line(tmp_path):
    path = _obj(tmp_path, "two\nlines.obj", b"v 0 0 0\n")
    with pytest.raises(InputError) as info:
        read_animation(path)
    assert "\n" not in str(info.value) and "two\\nlines.obj" in str(info.value)


def test_bytes_paths_are_accepted(tmp_path):
    assert read_animation(os.fsencode(_obj(tmp_path))).n_vertices == 4


# ---------------------------------------------------------------- what the fuzzing found


def test_huge_frame_count_is_refused_before_allocating(tmp_path):
    path = _write(tmp_path / "a.pc2", _pc2(points=4, samples=2**31 - 1, payload=bytes(68)))
    assert path.stat().st_size == 100
    assert run_reader(lambda: read_animation(_obj(tmp_path), path), [str(path)], 100) is None
    mdd = _write(tmp_path / "a.mdd", struct.pack(">ii", 2**31 - 1, 4) + bytes(92))
    assert run_reader(lambda: read_animation(_obj(tmp_path), mdd), [str(mdd)], 100) is None


def test_sequence_memory_follows_the_files_not_the_first_frame(tmp_path):
    # One big first frame, then many tiny files: (files x first frame's vertices) float64 was
    # allocated before the second file was read (here 150 MB; with more files a MemoryError).
    v = 30000
    big = b"v 0 0 0\n" * v + b"f 1 2 3\n"
    _write(tmp_path / "f0001.obj", big)
    for k in range(2, 210):
        _write(tmp_path / f"f{k:04d}.obj", TETRA_OBJ)
    assert run_reader(lambda: read_animation(tmp_path), [str(tmp_path / "f0002.obj")],
                      len(big) + 208 * len(TETRA_OBJ)) is None


@pytest.mark.parametrize("value", ["1e300", "-1e39", "3.4028236e38"])
def test_position_beyond_binary32_in_an_obj(tmp_path, value):
    path = _obj(tmp_path, data=TETRA_OBJ.replace(b"v 0 1 0", f"v 0 {value} 0".encode()))
    with pytest.raises(InputError, match=r"frame 1 of 1, vertex 3 \(1-based.*beyond the binary32 "
                                         r"range .*decoder's output"):
        read_animation(path)


def test_position_beyond_binary32_in_a_later_frame_of_a_sequence(tmp_path):
    _obj(tmp_path, "f1.obj")
    _obj(tmp_path, "f2.obj", TETRA_OBJ.replace(b"v 0 0 1", b"v 0 0 1e39"))
    with pytest.raises(InputError, match=r"frame 2 of 2, vertex 4 .*\[0.0, 0.0, 1e\+39\].*binary32"):
        read_animation(str(tmp_path / "f%d.obj"))


def test_validate_animation_binary32_limit():
    frames = np.zeros((3, 4, 3))
    frames[2, 1] = [0, -1e39, 0]
    frames[2, 3] = [1e300, 0, 0]
    with pytest.raises(InputError, match=r"frame 3 of 3, vertex 2 .*2 vertex position\(s\) are out"):
        validate_animation(frames, TETRA_F)
    # The largest float64 that rounds to a finite binary32 is accepted, as is -0.
    frames[2] = [[np.nextafter(2.0**128 - 2.0**103, 0), -0.0, 0]] * 4
    assert np.isfinite(validate_animation(frames, TETRA_F)[0].astype(np.float32)).all()
    if np.finfo(np.longdouble).max > 1e4000:
        big = np.zeros((1, 4, 3), dtype=np.longdouble)
        big[0, 0, 0] = np.longdouble("1e4000")
        with pytest.raises(InputError, match=r"vertex 1 .*1e\+4000.*binary32"):
            validate_animation(big, TETRA_F)


def test_validate_animation_ragged_lists():
    with pytest.raises(InputError, match="frames cannot be read as an array"):
        validate_animation([[[0, 0, 0]], [[0, 0, 0], [1, 1, 1]]], TETRA_F)
    with pytest.raises(InputError, match="faces cannot be read as an array"):
        validate_animation(np.zeros((1, 4, 3)), [[0, 1, 2], [0, 1]])


@pytest.mark.parametrize("line, message", [
    (b"v 1_0 0 0", r"m\.obj:1: vertex coordinate '1_0' is not a number \(no '_'"),
    (b"f 1_0 2 3", r"m\.obj:9: face vertex index '1_0' is not an integer"),
    (b"f /1 2 3", r"m\.obj:9: face vertex index '/1' is not an integer"),
    (b"f " + b"9" * 5000 + b" 1 2", r"m\.obj:9: face vertex index '9{40}\.\.\.' is out of range"),
    (b"f 1 2 " + b"x" * 5000, r"m\.obj:9: face vertex index 'x{40}\.\.\.' is not an integer"),
])
def test_obj_numbers_are_plain_and_messages_short(tmp_path, line, message):
    data = line + b"\n" + TETRA_OBJ if line.startswith(b"v") else TETRA_OBJ + line + b"\n"
    with pytest.raises(InputError, match=message) as info:
        read_animation(_obj(tmp_path, data=data))
    assert len(str(info.value)) < 300


def test_form_feed_separates_like_a_space(tmp_path):
    # "v\f0 1 0" was skipped as an unknown statement: every later index pointed one vertex off.
    anim = read_animation(_obj(tmp_path, data=TETRA_OBJ.replace(b"v 0 1 0", b"v\f0\v1 0")))
    assert np.array_equal(anim.frames[0, 2], [0, 1, 0])


def test_pattern_field_width_is_bounded(tmp_path):
    _obj(tmp_path, "1.obj")
    with pytest.raises(InputError, match="field width 999999999 is too large"):
        read_animation(str(tmp_path / "%0999999999d.obj"))


@pytest.mark.parametrize("times", [[0.0, 1e30], [0.0, 1e-30], [0.0, float("nan")]])
def test_absurd_mdd_times_give_no_rate_or_are_refused(tmp_path, times):
    # Issue 16: what encodes (check_timing, famc-encode) refuses nonsense timing; --fps
    # replaces it; readers of positions only still get no rate.
    mdd = _write(tmp_path / "a.mdd", struct.pack(">ii", 2, 4) + np.array(times, ">f4").tobytes()
                 + bytes(96))
    assert read_animation(_obj(tmp_path), mdd).fps is None
    with pytest.raises(InputError, match=r"a\.mdd: .*; fix the file or give --fps") as info:
        read_animation(_obj(tmp_path), mdd, check_timing=True)
    assert "\n" not in str(info.value)
    assert read_animation(_obj(tmp_path), mdd, fps=25, check_timing=True).fps == 25.0


# ---------------------------------------------------------------- config files


@pytest.mark.parametrize("data, message", [
    (b"\x89PNG\r\n\x1a\n\xff\xd8", r"not a text config file \(invalid UTF-8 at byte 0\)"),
    (b"qp = 30\n\0\0\0", r"not a text config file \(it contains NUL bytes\)"),
    (b"# x\nqp = 99\n", r"enc\.cfg:2: qp must be an integer in 0\.\.60, got 99"),
    (b"qp = 1_0\n", r"enc\.cfg:1: qp: expected an integer, got '1_0'"),
    (b"max_error = nan\n", r"enc\.cfg:1: max_error must be a positive number, got nan"),
    (b"crc = maybe\n", r"enc\.cfg:1: crc: expected true/false"),
    (b"criterion = fast\n", r"enc\.cfg:1: criterion must be 'paper' or 'increase'"),
    (b"colour = red\n", r"enc\.cfg:1: expected 'key = value' \(famc-encode --list-config prints every key\); "
                        r"unknown key 'colour'"),
    (b"rdoqq = true\n", r"enc\.cfg:1: expected 'key = value' \(did you mean 'rdoq'\?\); unknown key 'rdoqq'"),
    (b"qp = " + b"9" * 5000 + b"\n", r"enc\.cfg:1: qp: '9{60}'\.\.\. has too many digits"),
])
def test_bad_config_files(tmp_path, data, message):
    path = _write(tmp_path / "enc.cfg", data)
    with pytest.raises(OptionError, match=message) as info:
        from_options(path)
    # The bound is on famc's words: pytest's temporary path alone is 60+ characters.
    assert "\n" not in str(info.value) and len(str(info.value).replace(str(path), "")) < 400


def test_list_config_prints_every_key_a_config_file_takes(capsys):
    """The unknown-key message points at --list-config: it must name every key, one a line."""
    from dataclasses import fields

    from famc.encoder.cli import main
    from famc.encoder.config import EncoderConfig
    assert main(["--list-config"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(" ", 1)[0] for line in lines] == [f.name for f in fields(EncoderConfig)]


def test_config_file_with_a_byte_order_mark(tmp_path):
    path = _write(tmp_path / "enc.cfg", "\ufeffqp = 12\r\nmax-error = 0.01\n".encode())
    cfg = from_options(path, segment_frames=8)
    assert (cfg.qp, cfg.max_error, cfg.segment_frames) == (12, 0.01, 8)


# ---------------------------------------------------------------- option types in the Python API


@pytest.mark.parametrize("options, expected", [
    (dict(qp=np.int64(30)), dict(qp=30)),
    (dict(segment_frames=np.uint16(8), effort=np.int8(1)), dict(segment_frames=8, effort=1)),
    (dict(max_error=np.float32(0.25), deadzone=np.float64(0.75)), dict(max_error=0.25, deadzone=0.75)),
    (dict(transform_lambda=0), dict(transform_lambda=0.0)),
    (dict(crc=np.bool_(False)), dict(crc=False)),
])
def test_numpy_scalars_become_python_numbers(options, expected):
    for cfg in (EncoderConfig(**options), from_options(**options)):
        check(cfg)
        for key, value in expected.items():
            assert getattr(cfg, key) == value and type(getattr(cfg, key)) is type(value)


@pytest.mark.parametrize("options, message", [
    (dict(qp=True), r"qp must be an integer in 0\.\.60, got True \(bool\)"),
    (dict(qp=np.bool_(True)), r"qp must be an integer in 0\.\.60, got np\.True_ \(bool"),
    (dict(qp=30.0), r"qp must be an integer in 0\.\.60, got 30\.0"),
    (dict(qp="30"), r"qp must be an integer in 0\.\.60, got '30' \(str\)"),
    (dict(residual_qstep=False), r"residual_qstep must be an integer .* got False \(bool\)"),
    (dict(max_error=True), r"max_error must be a positive number, got True \(bool\)"),
    (dict(max_error="0.1"), r"max_error must be a positive number, got '0\.1' \(str\)"),
    (dict(deadzone=True), r"deadzone must be a number in 0\.5\.\.1 .*got True \(bool\)"),
    (dict(transform_lambda="0"), r"transform_lambda must be a number >= 0 .*got '0' \(str\)"),
    (dict(crc="no"), r"crc must be True or False, got 'no' \(str\)"),
    (dict(rdoq=1), r"rdoq must be True or False, got 1"),
    (dict(qp=np.arange(30).reshape(5, 6)), r"qp must be an integer in 0\.\.60, got array\(\[\[ ?0,"),
])
def test_wrong_option_types_are_refused_on_one_line(options, message):
    with pytest.raises(OptionError, match=message) as info:
        from_options(**options)
    assert "\n" not in str(info.value)
    with pytest.raises(OptionError, match=message):
        check(EncoderConfig(**options))


def test_number_option_set_to_none_is_refused():
    # None means "derive it" only for the options documented so; from_options skips None.
    with pytest.raises(OptionError, match=r"transform_lambda must be a number >= 0 .*got None"):
        check(EncoderConfig(transform_lambda=None))


def test_encode_api_takes_numpy_options_and_refuses_bool():
    from famc.decoder import decode
    from famc.encoder import encode
    frames = np.cumsum(np.random.default_rng(0).normal(scale=0.01, size=(4, 4, 3)), axis=0)
    frames += np.eye(4, 3)[None]
    data = encode(frames, TETRA_F, qp=np.int64(24), segment_frames=np.int32(4),
                  max_error=np.float32(0.01))
    assert decode(data).frames.shape == (4, 4, 3)
    with pytest.raises(OptionError, match=r"qp must be an integer in 0\.\.60, got True \(bool\)"):
        encode(frames, TETRA_F, qp=True)
