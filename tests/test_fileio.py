"""Atomic output and the overwrite guard (famc.bitstream.fileio)."""
from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from famc.bitstream import fileio
from famc.bitstream.errors import FamcError
from famc.bitstream.fileio import OutputError, atomic_write, refuse_overwrite_input
from famc.decoder.formats import write_animation, write_mdd, write_obj, write_pc2


class Boom(Exception):
    pass


def _leftovers(directory) -> list[str]:
    return sorted(os.listdir(directory))


def test_writes_and_replaces(tmp_path):
    target = tmp_path / "out.bin"
    with atomic_write(target) as f:
        f.write(b"first")
    with atomic_write(target) as f:
        f.write(b"second")
    assert target.read_bytes() == b"second"
    assert _leftovers(tmp_path) == ["out.bin"]


def test_new_file_gets_umask_permissions_not_private(tmp_path):
    mask = os.umask(0o022)
    try:
        with atomic_write(tmp_path / "a.bin") as f:
            f.write(b"x")
    finally:
        os.umask(mask)
    assert stat.S_IMODE((tmp_path / "a.bin").stat().st_mode) == 0o644


def test_replacing_keeps_existing_permissions(tmp_path):
    target = tmp_path / "a.bin"
    target.write_bytes(b"old")
    target.chmod(0o640)
    with atomic_write(target) as f:
        f.write(b"new")
    assert stat.S_IMODE(target.stat().st_mode) == 0o640


@pytest.mark.parametrize("exc", [Boom, KeyboardInterrupt])
def test_failure_leaves_no_file(tmp_path, exc):
    with pytest.raises(exc):
        with atomic_write(tmp_path / "out.bin") as f:
            f.write(b"half")
            raise exc()
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("exc", [Boom, KeyboardInterrupt])
def test_failure_keeps_previous_content(tmp_path, exc):
    target = tmp_path / "out.bin"
    target.write_bytes(b"precious")
    with pytest.raises(exc):
        with atomic_write(target) as f:
            f.write(b"garbage" * 1000)
            f.flush()
            raise exc()
    assert target.read_bytes() == b"precious"
    assert _leftovers(tmp_path) == ["out.bin"]


def test_text_mode_writes_lf_and_utf8(tmp_path):
    with atomic_write(tmp_path / "t.txt", "w") as f:
        f.write("a\nb\u00e9\n")
    assert (tmp_path / "t.txt").read_bytes() == "a\nb\u00e9\n".encode()


def test_bad_arguments(tmp_path):
    with pytest.raises(OutputError, match="mode 'ab' is not supported"):
        with atomic_write(tmp_path / "x", "ab"):
            pass
    with pytest.raises(OutputError, match="does not exist"):
        with atomic_write(tmp_path / "missing" / "x"):
            pass
    with pytest.raises(OutputError, match="is a directory"):
        with atomic_write(tmp_path):
            pass
    assert issubclass(OutputError, FamcError)


def test_symlink_target_is_replaced_through_the_link(tmp_path):
    real = tmp_path / "real.bin"
    real.write_bytes(b"old")
    link = tmp_path / "link.bin"
    link.symlink_to(real)
    with atomic_write(link) as f:
        f.write(b"new")
    assert link.is_symlink() and real.read_bytes() == b"new"


WRITERS = [
    ("a.pc2", lambda p, fr, fa: write_pc2(p, fr)),
    ("a.mdd", lambda p, fr, fa: write_mdd(p, fr)),
    ("a.obj", lambda p, fr, fa: write_obj(p, fr[0], fa)),
    ("b.obj", lambda p, fr, fa: write_animation(p, fr[:1], fa)),
]


@pytest.mark.parametrize("name, writer", WRITERS)
def test_every_writer_goes_through_atomic_write(tmp_path, monkeypatch, name, writer):
    target = tmp_path / name
    target.write_bytes(b"previous output")

    def failing_replace(src, dst):
        raise Boom("disk vanished")

    monkeypatch.setattr(fileio.os, "replace", failing_replace)
    frames = np.zeros((2, 3, 3), np.float32)
    with pytest.raises(Boom):
        writer(target, frames, np.array([[0, 1, 2]]))
    assert target.read_bytes() == b"previous output"
    assert _leftovers(tmp_path) == [name]


def test_refuse_overwrite_input(tmp_path):
    src = tmp_path / "in.obj"
    src.write_text("v 0 0 0\n")
    (tmp_path / "sub").mkdir()
    hard = tmp_path / "hard.obj"
    os.link(src, hard)
    soft = tmp_path / "soft.obj"
    soft.symlink_to(src)
    for same in (src, str(src), tmp_path / "sub" / ".." / "in.obj", hard, soft):
        with pytest.raises(OutputError, match="is the same file as input"):
            refuse_overwrite_input(same, None, tmp_path / "other.pc2", src)
    refuse_overwrite_input(tmp_path / "out.pc2", src, None)  # different: fine
    # Neither exists yet: compared as resolved paths.
    with pytest.raises(OutputError):
        refuse_overwrite_input(tmp_path / "new.pc2", tmp_path / "sub" / ".." / "new.pc2")
    refuse_overwrite_input(tmp_path / "new.pc2", tmp_path / "new.mdd")
