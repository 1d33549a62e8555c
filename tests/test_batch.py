"""famc-batch: a library of animations encoded on a real Dask LocalCluster (loopback, 2 workers).

Every stream must equal the one famc-encode writes for the same input and
options; a corrupt input is reported in the results CSV while the others
are written, and the exit code is 1.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

import pytest

from famc.decoder.formats import write_animation
from famc.decoder.formats.obj import write_obj, write_obj_sequence
from famc.encoder.batch.cli import COLUMNS, build_parser, main, plan
from famc.encoder.batch.inputs import BatchError, discover
from famc.encoder.batch.options import NOT_COPIED
from famc.encoder.cli import build_parser as encode_parser
from famc.encoder.cli import main as encode_main
from famc.encoder.samples import make_sample

OPTIONS = ["--qp", "24", "--segment-frames", "16"]


def _write_pair(folder: Path, base: str, sample: str, cache: str) -> None:
    s = make_sample(sample)
    write_obj(folder / f"{base}.obj", s.frames[0], s.faces)
    write_animation(folder / f"{base}.{cache}", s.frames, s.faces)


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
    """chain (OBJ + PC2), rigid (OBJ + MDD), wave (a sub-folder of OBJ frames), broken (bad PC2)."""
    lib = tmp_path_factory.mktemp("lib")
    _write_pair(lib, "chain", "articulated_chain", "pc2")
    _write_pair(lib, "rigid", "rigid_parts", "mdd")
    wave = make_sample("elastic_wave")
    write_obj_sequence(lib / "wave", wave.frames, wave.faces)
    write_obj(lib / "broken.obj", wave.frames[0], wave.faces)
    (lib / "broken.pc2").write_bytes(b"POINTCACHE2\0" + bytes(7))
    return lib


@pytest.fixture(scope="module")
def scheduler() -> str:
    """The address of a LocalCluster as the issue specifies: 2 processes on loopback, no dashboard."""
    distributed = pytest.importorskip("distributed")
    # The test process encodes first (warm numba cache), so the workers load the kernels.
    encode_main(["--sample", "articulated_chain", "-b", os.devnull, "-q"])
    # scheduler_kwargs: its HTTP server (health, metrics; no dashboard) on any free port.
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cluster:
        yield cluster.scheduler_address


def _reference(tmp: Path, name: str, inputs: list[str], options: list[str], capsys) -> tuple[bytes, str]:
    """The stream and reconstruction MD5 famc-encode writes for ``inputs`` and ``options``."""
    out = tmp / f"{name}.ref.famc"
    capsys.readouterr()
    assert encode_main([*inputs, "-b", str(out), "-q", "--md5", *options]) == 0
    return out.read_bytes(), capsys.readouterr().out.split()[-1]


def _rows(path: Path) -> dict[str, dict[str, str]]:
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == COLUMNS
        return {Path(r["input"]).stem: r for r in reader}


def test_library_streams_equal_famc_encode(library, scheduler, tmp_path, capsys):
    out = tmp_path / "out"
    code = main([str(library), "--out", str(out), "--scheduler", scheduler, "-q", *OPTIONS])
    err = capsys.readouterr().err
    assert code == 1
    assert "1 of 4 input(s) failed" in err and "broken.pc2" in err
    rows = _rows(out / "famc-batch.csv")
    assert set(rows) == {"broken", "chain", "rigid", "wave"}
    cases = {"chain": ["-i", str(library / "chain.obj"), "--cache", str(library / "chain.pc2")],
             "rigid": ["-i", str(library / "rigid.obj"), "--cache", str(library / "rigid.mdd")],
             "wave": ["-i", str(library / "wave")]}
    for name, inputs in cases.items():
        data, md5 = _reference(tmp_path, name, inputs, OPTIONS, capsys)
        row = rows[name]
        assert (out / f"{name}.famc").read_bytes() == data, name
        assert row["status"] == "ok" and row["error"] == "" and row["md5"] == md5
        assert row["stream"] == str(out / f"{name}.famc") and int(row["bytes"]) == len(data)
        frames, vertices = int(row["frames"]), int(row["vertices"])
        assert float(row["bpvf"]) == pytest.approx(8 * len(data) / (frames * vertices), abs=1e-4)
        assert 0 < float(row["kg"]) < 1 and row["qp"] == "24" and float(row["encode_s"]) > 0
        assert row["worker"].startswith("tcp://127.0.0.1:")
    bad = rows["broken"]
    assert bad["status"] == "failed" and "broken.pc2" in bad["error"] and bad["bytes"] == ""
    assert not (out / "broken.famc").exists()


def test_manifest_options_per_file(library, scheduler, tmp_path, capsys):
    config = tmp_path / "faces.cfg"
    config.write_text("keep_face_order = true\n")
    manifest = tmp_path / "clips.csv"
    manifest.write_text("input,cache,output,qp,no-rdoq,config\n"
                        f"{library / 'chain.obj'},{library / 'chain.pc2'},,18,,\n"
                        f"{library / 'wave'},,wave-plain.famc,,yes,\n"
                        f"{library / 'rigid.obj'},,,,,faces.cfg\n")
    out = tmp_path / "out"
    assert main([str(manifest), "--out", str(out), "--scheduler", scheduler, "-q", *OPTIONS]) == 0
    cases = {"chain.famc": (["-i", str(library / "chain.obj"), "--cache", str(library / "chain.pc2")],
                            ["--qp", "18"]),
             "wave-plain.famc": (["-i", str(library / "wave")], ["--no-rdoq"]),
             "rigid.famc": (["-i", str(library / "rigid.obj"), "--cache", str(library / "rigid.mdd")],
                            ["-c", str(config)])}
    for stream, (inputs, extra) in cases.items():
        data, _ = _reference(tmp_path, stream, inputs, [*OPTIONS, *extra], capsys)
        assert (out / stream).read_bytes() == data, stream
    rows = _rows(out / "famc-batch.csv")
    assert rows["chain"]["qp"] == "18" and rows["wave"]["stream"] == str(out / "wave-plain.famc")


def test_failed_tasks_are_retried(scheduler, tmp_path):
    distributed = pytest.importorskip("distributed")
    from famc.encoder.batch.cli import run_tasks
    from famc.encoder.batch.task import Outcome

    marker = tmp_path / "tried"

    def flaky(task: str) -> Outcome:
        # Fails on the first try only (the marker is seen by every worker process).
        if not os.path.exists(marker):
            open(marker, "w").close()
            raise RuntimeError("worker hiccup")
        return Outcome(bytes=1, worker="w")

    with distributed.Client(scheduler) as client:
        assert run_tasks(client, {0: "a"}, retries=1, fn=flaky)[0].ok
        marker.unlink()
        failed = run_tasks(client, {0: "a"}, retries=0, fn=flaky)[0]
    assert not failed.ok and "RuntimeError: worker hiccup" in failed.error


def test_default_local_cluster_and_glob(library, tmp_path, capsys):
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    assert main([str(library / "ch*.pc2"), "--out", str(out), "--workers", "2", *OPTIONS]) == 0
    data, _ = _reference(tmp_path, "chain", ["-i", str(library / "chain.obj"), "--cache",
                                             str(library / "chain.pc2")], OPTIONS, capsys)
    assert (out / "chain.famc").read_bytes() == data
    assert list(_rows(out / "famc-batch.csv")) == ["chain"]


def test_batch_accepts_every_encoder_option_of_famc_encode():
    parser, options = build_parser()
    encode = {s for a in encode_parser()._actions if a.dest not in NOT_COPIED
              for s in a.option_strings}
    batch = {s for a in parser._actions for s in a.option_strings}
    assert encode <= batch
    args = parser.parse_args(["lib", "--out", "o", "--qp", "40", "--no-rdoq", "--target-kg", "0.2"])
    config, target = options.config(args)
    assert config.qp == 40 and config.rdoq is False and target == ("kg", 0.2)
    with pytest.raises(SystemExit):
        parser.parse_args(["lib", "--out", "o", "--target-kg", "1", "--target-rmse", "1"])


def test_discovery_of_folders_globs_and_caches(tmp_path):
    s = make_sample("single_triangle")
    for name in ("a.obj", "b.obj", "lone.obj", "both.obj"):
        write_obj(tmp_path / name, s.frames[0], s.faces)
    for name in ("a.pc2", "b.MDD", "orphan.pc2", "both.pc2", "both.mdd"):
        (tmp_path / name).write_bytes(b"")
    write_obj_sequence(tmp_path / "seq", s.frames, s.faces)
    jobs, notes = discover([str(tmp_path)], "out", set())
    found = {Path(j.input).name: j for j in jobs}
    assert set(found) == {"a.obj", "b.obj", "both.obj", "orphan.pc2", "seq"}
    assert found["a.obj"].cache.endswith("a.pc2") and found["b.obj"].cache.endswith("b.MDD")
    assert found["seq"].output == os.path.join("out", "seq.famc") and found["seq"].cache is None
    assert "both" in found["both.obj"].error and "without its mesh" in found["orphan.pc2"].error
    assert len(notes) == 1 and "lone.obj" in notes[0]
    # A glob over the pair's two files is one animation; a lone .obj named alone is one frame.
    jobs, _ = discover([str(tmp_path / "a.*"), str(tmp_path / "lone.obj")], "out", set())
    assert [(Path(j.input).name, j.cache and Path(j.cache).name) for j in jobs] == \
        [("a.obj", "a.pc2"), ("lone.obj", None)]
    # A folder holding OBJ frames only is one animation; a glob matching nothing is a failed input.
    jobs, _ = discover([str(tmp_path / "seq"), str(tmp_path / "nothing*")], "out", set())
    assert jobs[0].input == str(tmp_path / "seq") and jobs[0].error is None
    assert jobs[1].error == "the glob matches no file"


def test_manifest_with_an_unknown_column_is_refused(tmp_path):
    manifest = tmp_path / "m.csv"
    manifest.write_text("input,qpp\nx.obj,3\n")
    with pytest.raises(BatchError, match="unknown column.*'qpp'"):
        discover([str(manifest)], "out", {"qp"})


def test_no_stream_overwrites_an_input(library, tmp_path):
    manifest = tmp_path / "m.csv"
    manifest.write_text("input,output,qp\n"
                        f"{library / 'chain.obj'},{library / 'rigid.mdd'},\n"
                        f"{library / 'rigid.obj'},,abc\n"
                        f"{library / 'wave'},,\n")
    parser, options = build_parser()
    args = parser.parse_args([str(manifest), "--out", str(tmp_path)])
    jobs, _ = discover(args.inputs, str(tmp_path), options.keys)
    tasks, rows = plan(jobs, args, options, str(tmp_path / "r.csv"))
    assert list(tasks) == [2] and sorted(rows) == [0, 1]
    assert "is an input of the batch" in rows[0]["error"]
    assert "column qp: expected int" in rows[1]["error"]
    from famc.bitstream.fileio import OutputError
    with pytest.raises(OutputError, match="results table"):
        plan(jobs, args, options, str(library / "chain.pc2"))


def test_batch_timing_and_weld_options_reach_the_task(tmp_path):
    """--fps, --weld-tolerance, --no-weld and --texcoord-precision are famc-encode's own
    definitions (copied, so they cannot drift) and reach the encode; -o REC is not a batch option."""
    from famc.decoder.api import iter_frames
    from famc.encoder.batch.inputs import Job
    from famc.encoder.batch.task import encode_task
    s = make_sample("rigid_parts", parts=2, resolution=4, frames=6, seed=2)
    write_obj(tmp_path / "a.obj", s.frames[0], s.faces)
    write_animation(tmp_path / "a.pc2", s.frames, s.faces)
    parser, options = build_parser()
    for flag in ("--fps", "--weld-tolerance", "--no-weld", "--texcoord-precision"):
        theirs = next(a for a in encode_parser()._actions if flag in a.option_strings)
        ours = next(a for a in parser._actions if flag in a.option_strings)
        assert (ours.type, ours.help, ours.dest) == (theirs.type, theirs.help, theirs.dest)
    assert not any("--output" in a.option_strings for a in parser._actions)
    args = parser.parse_args([str(tmp_path), "--out", str(tmp_path / "o"), "--fps", "24", "--no-weld",
                              "--weld-tolerance", "0.01", "--texcoord-precision", "0", "--qp", "20"])
    (tmp_path / "o").mkdir()
    job = Job(str(tmp_path / "a.obj"), str(tmp_path / "a.pc2"), str(tmp_path / "o" / "a.famc"))
    tasks, failed = plan([job], args, options, str(tmp_path / "o" / "t.csv"))
    task = tasks[0]
    assert not failed and task.fps == 24.0
    assert (task.config.weld, task.config.weld_tolerance, task.config.texcoord_precision) == (False, 0.01, 0.0)
    assert encode_task(task).ok
    assert iter_frames((tmp_path / "o" / "a.famc").read_bytes())[0].fps == 24.0
    row = options.namespace(args, {"fps": "30"})                    # a manifest column overrides it
    assert row.fps == 30.0
    bad = parser.parse_args([str(tmp_path), "--out", str(tmp_path / "o"), "--fps", "0"])
    _, failed = plan([job], bad, options, str(tmp_path / "o" / "t.csv"))
    assert "--fps" in failed[0]["error"]
