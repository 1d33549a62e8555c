"""famc-batch's split: one animation's segments coded across a real LocalCluster (loopback, 2 workers).

The stream must be famc-encode's byte for byte whichever way the frames reach
the workers (a point cache each worker maps itself, or windows of frames in
memory shipped to them), and a task that fails is retried or the animation is
reported failed, with no stream written: never a wrong one.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

import pytest

from famc.decoder.formats import write_animation
from famc.decoder.formats.obj import write_obj, write_obj_sequence
from famc.encoder.batch import split
from famc.encoder.batch.cli import main
from famc.encoder.cli import main as encode_main
from famc.encoder.config import from_options
from famc.encoder.formats import open_animation
from famc.encoder.pipeline import encode_animation
from famc.encoder.samples import make_sample

# articulated_chain: 40 frames, 5 segments of 8 frames (the last segment as long as the others).
OPTIONS = ["--qp", "24", "--segment-frames", "8"]


@pytest.fixture(autouse=True)
def small_tasks(monkeypatch):
    """A task per segment or two, so that the tiny animations make several tasks."""
    monkeypatch.setattr(split, "TASK_MIN_WORK", 500)


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
    """chain (OBJ + PC2: the workers map it), wave (a sub-folder of OBJ frames: read into memory)."""
    lib = tmp_path_factory.mktemp("lib")
    s = make_sample("articulated_chain")
    write_obj(lib / "chain.obj", s.frames[0], s.faces)
    write_animation(lib / "chain.pc2", s.frames, s.faces)
    wave = make_sample("elastic_wave")
    write_obj_sequence(lib / "wave", wave.frames, wave.faces)
    return lib


@pytest.fixture(scope="module")
def client():
    """A client of a LocalCluster as the issue specifies: 2 processes on loopback, no dashboard."""
    distributed = pytest.importorskip("distributed")
    encode_main(["--sample", "articulated_chain", "-b", os.devnull, "-q"])   # warm numba cache
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cluster, \
            distributed.Client(cluster) as c:
        yield c


def _reference(tmp: Path, inputs: list[str], capsys) -> tuple[bytes, str]:
    out = tmp / "ref.famc"
    capsys.readouterr()
    assert encode_main([*inputs, "-b", str(out), "-q", "--md5", *OPTIONS]) == 0
    return out.read_bytes(), capsys.readouterr().out.split()[-1]


def test_segment_ranges_cover_every_segment_once():
    assert split.segment_ranges(5, 10**9, 2) == [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)]
    assert split.segment_ranges(100, 10**9, 2) == [(0, 12), (12, 25), (25, 38), (38, 50), (50, 62),
                                                   (62, 75), (75, 88), (88, 100)]
    assert split.segment_ranges(100, 2000, 2) == [(0, 25), (25, 50), (50, 75), (75, 100)]
    assert split.segment_ranges(3, 10, 2) == [(0, 3)]          # too little work: one task


def test_auto_splits_only_an_animation_longer_than_a_workers_share():
    big = split.SPLIT_MIN_WORK
    assert split.should_split(big, big, 2)                      # alone in its batch
    assert split.should_split(big, big + big // 2, 2)           # most of the batch
    assert not split.should_split(big, 3 * big, 2)              # one clip of many: it fills a worker
    assert not split.should_split(big - 1, big - 1, 2)          # short: the split costs more
    assert not split.should_split(big, big, 1)                  # nowhere to split it to


def test_batch_split_streams_equal_famc_encode(library, client, tmp_path, capsys):
    out = tmp_path / "out"
    scheduler = client.scheduler.address
    assert main([str(library), "--out", str(out), "--scheduler", scheduler, "-q",
                 "--split-segments", "always", *OPTIONS]) == 0
    with open(out / "famc-batch.csv", newline="") as f:
        rows = {Path(r["input"]).stem: r for r in csv.DictReader(f)}
    cases = {"chain": ["-i", str(library / "chain.obj"), "--cache", str(library / "chain.pc2")],
             "wave": ["-i", str(library / "wave")]}
    for name, inputs in cases.items():
        data, md5 = _reference(tmp_path, inputs, capsys)
        row = rows[name]
        assert (out / f"{name}.famc").read_bytes() == data, name
        assert row["status"] == "ok" and row["md5"] == md5 and int(row["bytes"]) == len(data)
        assert 0 < float(row["kg"]) < 1 and row["qp"] == "24"
        workers = row["worker"].split()
        assert workers and all(w.startswith("tcp://127.0.0.1:") for w in workers), row["worker"]


def test_library_split_of_arrays_and_of_shipped_cache_frames(library, client):
    cfg = from_options(None, qp=24, segment_frames=8)
    s = make_sample("articulated_chain")
    local = encode_animation(s.frames, s.faces, cfg)
    done = split.encode_split(client, s.frames, s.faces, cfg)          # windows of the array shipped
    assert done.data == local.data and done.md5 == local.md5
    assert (done.reconstruction == local.reconstruction).all()
    anim = open_animation(library / "chain.obj", library / "chain.pc2")
    streamed = encode_animation(anim.frames, anim.faces, cfg, fps=anim.fps)
    shipped = split.encode_split(client, anim.frames, anim.faces, cfg, fps=anim.fps, ship_frames=True)
    assert shipped.data == streamed.data == local.data
    assert (shipped.distortion, shipped.max_error) == (streamed.distortion, streamed.max_error)


def _flaky(marker: str, how: str):
    """``code_range`` failing once (the marker is seen by every worker) on the segments from 2."""
    def fn(model, grid, cfg, first, end):
        if first <= 2 < end and not os.path.exists(marker):
            open(marker, "w").close()
            if how == "die":
                os._exit(1)                 # the worker process dies mid-task
            raise RuntimeError("worker hiccup")
        return split.code_range(model, grid, cfg, first, end)
    return fn


@pytest.mark.parametrize("how", ["raise", "die"])
def test_a_failed_segment_task_is_retried_into_the_same_stream(client, tmp_path, how):
    cfg = from_options(None, qp=24, segment_frames=8)
    s = make_sample("articulated_chain")
    local = encode_animation(s.frames, s.faces, cfg)
    coder = split.DaskSegments(client, retries=1, fn=_flaky(str(tmp_path / "tried"), how))
    done = encode_animation(s.frames, s.faces, cfg, segment_coder=coder)
    assert (tmp_path / "tried").exists() and done.data == local.data


def test_a_segment_task_failing_for_good_fails_that_animation_only(library, client, tmp_path,
                                                                   monkeypatch, capsys):
    marker = str(tmp_path / "tried")
    real = split.DaskSegments

    def failing(c, retries=2, **kw):        # the chain's third segment fails on its only try
        return real(c, retries=0, fn=_flaky(marker, "raise"))
    monkeypatch.setattr(split, "DaskSegments", failing)
    out = tmp_path / "out"
    code = main([str(library / "chain.pc2"), str(library / "wave"), "--out", str(out), "-q",
                 "--scheduler", client.scheduler.address, "--split-segments", "always", "--retries", "0",
                 *OPTIONS])
    err = capsys.readouterr().err
    assert code == 1 and "1 of 2 input(s) failed" in err and "worker hiccup" in err
    with open(out / "famc-batch.csv", newline="") as f:
        rows = {Path(r["input"]).stem: r for r in csv.DictReader(f)}
    assert rows["chain"]["status"] == "failed" and "RuntimeError: worker hiccup" in rows["chain"]["error"]
    assert not (out / "chain.famc").exists()                    # no stream rather than a wrong one
    assert rows["wave"]["status"] == "ok" and (out / "wave.famc").exists()


def test_which_animations_split(tmp_path):
    from famc.encoder.batch.cli import split_jobs
    from famc.encoder.batch.task import Task
    sizes = {"long": split.SPLIT_MIN_WORK, "short": 1000}
    for name, work in sizes.items():            # sparse files: only their size is read
        with open(tmp_path / f"{name}.pc2", "wb") as f:
            f.truncate(12 * work)
    cfg = from_options(None, qp=24)
    tasks = {0: Task("long.obj", str(tmp_path / "long.pc2"), "a.famc", cfg),
             1: Task("short.obj", str(tmp_path / "short.pc2"), "b.famc", cfg),
             3: Task("seq", None, "d.famc", cfg)}
    assert split_jobs(tasks, "auto", 2) == {0}
    assert split_jobs(tasks, "auto", 1) == set()
    assert split_jobs(tasks, "always", 2) == {0, 1, 3}
    assert split_jobs(tasks, "never", 2) == set()
    tasks[2] = Task("long.obj", str(tmp_path / "long.pc2"), "c.famc", cfg, target=("kg", 0.1))
    assert split_jobs(tasks, "auto", 2) == set()          # two long clips fill the two workers
    assert split_jobs({2: tasks[2]}, "always", 2) == set()    # rate control's trials are not split
    effort = from_options(None, qp=24, effort=1)
    assert split_jobs({0: Task("long.obj", str(tmp_path / "long.pc2"), "a.famc", effort)}, "always", 2) == set()
