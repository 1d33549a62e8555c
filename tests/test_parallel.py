"""Issue 15 item 2: ``--jobs N`` — the same stream for every N, worker errors as one line,
Ctrl-C leaving nothing behind (encoder/parallel.py)."""
from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import famc.encoder
from famc.encoder import parallel, pipeline, segment_coding, segment_search, workers
from famc.encoder.cli import main as encode_main
from famc.encoder.config import EncoderConfig, from_options
from famc.encoder.errors import InputError, OptionError
from famc.encoder.samples import make_sample

#: 40 frames in segments of 8: five segments.
SAMPLE, SEGMENT_FRAMES = "articulated_chain", 8
_real_candidate = segment_coding.segment_candidate


@pytest.fixture
def no_thresholds(monkeypatch):
    """Pool and threads even for the tiny sample (the forked workers inherit the patch)."""
    monkeypatch.setattr(parallel, "POOL_MIN_WORK", 0)
    monkeypatch.setattr(parallel, "THREAD_MIN_WORK", 0)
    monkeypatch.setattr(parallel, "MIN_BLOCK_VERTICES", 1)


def _only_in_workers(monkeypatch) -> None:
    """segment_candidate refuses to run in this process: a --jobs 2 encode that passes
    coded every candidate of every segment in a worker."""
    parent, real = os.getpid(), segment_coding.segment_candidate

    def in_worker(*args, **kwargs):
        assert os.getpid() != parent, "a segment was coded in the parent"
        return real(*args, **kwargs)
    monkeypatch.setattr(segment_coding, "segment_candidate", in_worker)


def test_the_stream_is_the_same_for_every_number_of_jobs(no_thresholds, monkeypatch, tmp_path, capsys):
    s = make_sample(SAMPLE)
    serial = pipeline.encode_animation(s.frames, s.faces, EncoderConfig(segment_frames=SEGMENT_FRAMES,
                                                                        jobs=1))
    assert serial.data and len(range(0, s.frames.shape[0], SEGMENT_FRAMES)) >= 3
    split = []
    from famc.encoder.segmentation import merging
    real = merging.error_rows_direct

    def counted(x, yt, A, lo, hi):
        split.append((lo, hi, x.shape[0]))
        return real(x, yt, A, lo, hi)
    monkeypatch.setattr(merging, "error_rows_direct", counted)
    _only_in_workers(monkeypatch)
    api = famc.encoder.encode(s.frames, s.faces, segment_frames=SEGMENT_FRAMES, jobs=2)
    assert api == serial.data
    # the error rows ran on two threads, each on a part of the vertices
    assert split and all(hi - lo < V for lo, hi, V in split)
    streams = []
    for jobs in ("1", "2"):
        out = tmp_path / f"j{jobs}.famc"
        if jobs == "1":
            monkeypatch.setattr(segment_coding, "segment_candidate", _real_candidate)
        else:
            _only_in_workers(monkeypatch)
        assert encode_main(["--sample", SAMPLE, "--segment-frames", str(SEGMENT_FRAMES), "-q",
                            "--jobs", jobs, "-b", str(out)]) == 0
        streams.append(out.read_bytes())
    assert streams == [serial.data] * 2




def test_uneven_segments_and_a_walking_precision_give_the_same_stream(no_thresholds, monkeypatch):
    # 40 frames in segments of 16 (16/16/8), the precision free to walk two bits past the
    # window: the candidates asked for after the window are tasks too (segment_search._Search).
    s = make_sample(SAMPLE)
    cfg = EncoderConfig(segment_frames=16, linear_bits_walk=2, jobs=1)
    serial = pipeline.encode_animation(s.frames, s.faces, cfg)
    _only_in_workers(monkeypatch)
    split = pipeline.encode_animation(s.frames, s.faces, EncoderConfig(segment_frames=16,
                                                                       linear_bits_walk=2, jobs=2))
    assert split.data == serial.data


class _Payload:
    ctx = None


def test_a_search_asking_in_rounds_chooses_as_the_serial_one(no_thresholds, monkeypatch):
    """searched_segments with searches that ask for more candidates after each answer
    (and ties): the workers' segments are the serial choices, in order."""
    monkeypatch.setattr(parallel, "current_jobs", lambda: 2)
    score = lambda i, key: float((i * 7 + key * 3) % 5)        # noqa: E731 — ties on purpose

    def search(i):
        costs = yield [0, 1, 2]
        best = min(sorted(costs), key=costs.__getitem__)
        while best < 4 + i % 3:            # a walk of a different length per segment
            costs = yield [best + 1, best + 1]
            best += 1
        return best

    def candidate(i, key):
        return score(i, key), _Payload(), np.full(3, 10 * i + key)

    def serial(i):
        gen, costs = search(i), {}
        try:
            wanted = next(gen)
            while True:
                costs.update({k: score(i, k) for k in wanted})
                wanted = gen.send(costs)
        except StopIteration as stop:
            return "serial", np.full(3, 10 * i + stop.value)
    ctx = object()
    got = list(segment_search.searched_segments(serial, search, candidate, lambda p, r: (p, r), 5, ctx,
                                          work=1))
    want = [serial(i)[1] for i in range(5)]
    assert [p.ctx for p, _ in got] == [ctx] * 5           # the parent's context given back
    assert all(np.array_equal(r, w) for (_, r), w in zip(got, want))
    monkeypatch.setattr(parallel, "current_jobs", lambda: 1)
    assert [r.tolist() for _, r in segment_search.searched_segments(serial, search, candidate, None, 5,
                                                               ctx, work=1)] == \
        [w.tolist() for w in want]


def test_an_error_in_a_worker_is_the_same_one_line_error(no_thresholds, monkeypatch, tmp_path, capsys):
    def fails(model, A, index, cfg, bl):
        if index == 2:
            raise InputError(f"segment {index} cannot be coded\n(second line)")
        return _real_candidate(model, A, index, cfg, bl)
    monkeypatch.setattr(segment_coding, "segment_candidate", fails)
    out = tmp_path / "x.famc"
    messages = []
    for jobs in ("1", "2"):
        assert encode_main(["--sample", SAMPLE, "--segment-frames", str(SEGMENT_FRAMES), "-q",
                            "--jobs", jobs, "-b", str(out)]) == 1
        messages.append(capsys.readouterr().err)
    assert messages[0] == messages[1]
    assert messages[0].startswith("famc-encode: error: segment 2 cannot be coded")
    assert messages[0].count("\n") == 1 and "Traceback" not in messages[0]
    assert list(tmp_path.iterdir()) == []


def test_the_reach_refusal_beside_the_segmentation_is_the_serial_one(tmp_path, capsys):
    # With --jobs the reach check runs beside the segmentation (parallel.alongside): an input
    # beyond famc's reach is refused with the same one line.
    from famc.decoder.formats.obj import write_obj
    from famc.decoder.formats.pc2 import write_pc2
    s = make_sample(SAMPLE)
    frames = s.frames.astype(np.float32).copy()
    frames[7, 3] += 1e7 * float(np.ptp(frames[0]))
    write_obj(tmp_path / "far.obj", frames[0], s.faces)
    write_pc2(tmp_path / "far.pc2", frames)
    messages = []
    for jobs in ("1", "2"):
        assert encode_main(["-i", str(tmp_path / "far.obj"), "--cache", str(tmp_path / "far.pc2"), "-q",
                            "--jobs", jobs, "-b", str(tmp_path / "far.famc")]) == 1
        messages.append(capsys.readouterr().err)
    assert messages[0] == messages[1]
    assert "frame 8, vertex 4: the position is" in messages[0] and messages[0].count("\n") == 1


def test_a_check_alongside_refuses_in_the_serial_order():
    def refuses():
        raise InputError("refused")

    def body_fails():
        raise ValueError("the body failed")
    for jobs in (1, 2):
        with parallel.using(jobs):
            with pytest.raises(InputError, match="refused"):
                with parallel.alongside(refuses):
                    body_fails()
            with pytest.raises(ValueError, match="the body failed"):
                with parallel.alongside(lambda: None):
                    body_fails()
            with pytest.raises(KeyboardInterrupt):
                with parallel.alongside(refuses if jobs == 2 else lambda: None):
                    raise KeyboardInterrupt
            seen = []
            with parallel.alongside(seen.append, jobs):
                pass
            assert seen == [jobs]


def test_frames_read_ahead_come_in_order(monkeypatch):
    for jobs in (1, 2):
        with parallel.using(jobs):
            assert list(parallel.read_ahead(lambda k: k * k, range(5))) == [(k, k * k) for k in range(5)]
            with pytest.raises(InputError, match="chunk 3"):
                for _ in parallel.read_ahead(lambda k: (_ for _ in ()).throw(InputError(f"chunk {k}"))
                                             if k == 3 else k, range(5)):
                    pass


def test_an_unpicklable_worker_error_still_reaches_the_parent(no_thresholds, monkeypatch):
    class Odd(Exception):
        def __init__(self, a, b):
            super().__init__(f"{a}/{b}")
    monkeypatch.setattr(parallel, "current_jobs", lambda: 2)

    def task(i):
        if i == 1:
            raise Odd("x", "y")
        return i
    with pytest.raises(RuntimeError, match="Odd: x/y"):
        list(workers.ordered_map(task, 3, work=1))


def test_a_worker_that_dies_is_an_error_not_a_hang(no_thresholds, monkeypatch):
    monkeypatch.setattr(parallel, "current_jobs", lambda: 2)

    def task(i):
        if i == 2:
            os._exit(3)
        return i
    with pytest.raises(RuntimeError, match="exit code 3"):
        list(workers.ordered_map(task, 4, work=1))


def test_vertex_blocks_are_joined_in_order(no_thresholds):
    # the error rows of ranges of vertices on three threads, joined: the serial rows
    from famc.encoder.segmentation.merging import Motion, few_error_rows, part_stats
    rng = np.random.default_rng(4)
    motion = Motion.from_frames(rng.normal(size=(5, 200, 3)))
    stats = part_stats(motion, None, rng.integers(0, 3, size=200), 3)
    with parallel.using(1):
        serial = few_error_rows(motion, stats)
    with parallel.using(3):
        assert len(parallel.vertex_blocks(200, work=1)) == 3
        split = few_error_rows(motion, stats)
    assert serial.shape == (3, 200) and np.array_equal(serial, split)
    x = np.arange(30.0).reshape(10, 3)
    with parallel.using(3), parallel.block_runner(parallel.vertex_blocks(10, work=1)) as run:
        assert np.array_equal(np.concatenate(run(lambda b: x[b] * 2.0)), x * 2.0)


def _skinning_problem(V: int = 301, F: int = 9, K: int = 7, L: int = 5):
    """Random eq.-7 inputs: frames, first frame, transforms and padded influence sets."""
    rng = np.random.default_rng(15)
    frames = rng.normal(size=(F, V, 3))
    A = np.tile(np.eye(3, 4), (K, F, 1, 1)) + 0.1 * rng.normal(size=(K, F, 3, 4))
    indices = rng.integers(0, K, size=(V, L))
    valid = rng.random((V, L)) < 0.7
    valid[:, 0] = True
    return frames, frames[0], A, (indices, valid)


def test_the_skinning_fit_split_over_vertex_blocks_is_the_serial_one(no_thresholds, monkeypatch):
    from famc.encoder import skinning, skinning_fit
    frames, X1, A, sets = _skinning_problem()
    # Frame chunks of 2 frames: the blocks accumulate over several chunks.
    monkeypatch.setattr(skinning_fit, "CHUNK_ELEMENTS", 2 * 12 * X1.shape[0] * sets[0].shape[1])
    runs = {}
    for jobs in (1, 2, 3):
        with parallel.using(jobs):
            assert len(parallel.vertex_blocks(X1.shape[0], work=1)) == jobs
            ne = skinning_fit.normal_equations(frames, X1, A, *sets)
            pruned = skinning.prune_influences(frames, X1, A, sets, keep=3)
            runs[jobs] = (ne.G, ne.b, ne.c, *pruned,
                          *skinning.sparsify(frames, X1, A, sets, 3, min_gain=0.05))
    assert runs[1][0].shape == (301, 4, 4) and runs[1][-3].shape[1] <= 3
    for jobs in (2, 3):
        for serial, split in zip(runs[1], runs[jobs]):
            assert serial.dtype == split.dtype and np.array_equal(serial, split)


def test_the_error_rows_in_lanes_are_the_ones_vertex_by_vertex():
    # error_rows_direct sums LANES vertices side by side: the same bits as vertex by vertex,
    # on whole blocks of LANES vertices, a ragged last block, one part, and a thread's range.
    from famc.encoder.segmentation import table_kernels as tk
    from famc.encoder.segmentation.merging import Motion
    rng = np.random.default_rng(15)
    for V, F, K in ((1, 1, 2), (tk.LANES + 3, 4, 3), (2 * tk.LANES, 3, 2), (150, 6, 5)):
        motion = Motion.from_frames(rng.normal(size=(F, V, 3)))
        x, yv, yt = 10.0 * motion.x, motion.yv, motion.yt
        A = rng.normal(size=(K, F, 3, 4))
        by_vertex = tk._rows_by_vertex(x, yv, A)
        assert np.array_equal(tk.error_rows_direct(x, yt, A, 0, V), by_vertex)
        assert np.array_equal(tk.error_rows_direct(x, yt, A, V // 3, V), by_vertex[:, V // 3:])
        assert np.array_equal(tk.error_rows_direct(x, yt, A[:1], 0, V), by_vertex[:1])
        assert np.all(by_vertex >= 0.0) and by_vertex.shape == (K, V)


def test_no_fork_while_a_thread_of_ours_is_alive(no_thresholds, monkeypatch):
    # A lock a live famc thread holds at a fork stays held in the child for good: a pool that
    # would fork beside one (two encodes in two threads of an application) runs serially,
    # with the same results; once the thread has ended, the same calls fork.
    import threading
    forks = []
    real = workers._Workers
    monkeypatch.setattr(workers, "_Workers", lambda *a: forks.append(a) or real(*a))
    here = os.getpid()
    release = threading.Event()
    with parallel.using(2):
        with parallel.alongside(release.wait):          # a famc-jobs thread until released
            assert parallel.threads_alive()
            assert list(workers.ordered_map(lambda i: (i, os.getpid()), 3, work=1)) == \
                [(i, here) for i in range(3)]
            with workers.in_fork(os.getpid, work=1) as twin:
                assert twin.result() == here
            assert not forks
            release.set()
        assert not parallel.threads_alive()
        got = list(workers.ordered_map(lambda i: (i, os.getpid()), 3, work=1))
        with workers.in_fork(os.getpid, work=1) as twin:
            pid = twin.result()
    assert [i for i, _ in got] == [0, 1, 2] and all(pid != here for _, pid in got)
    assert pid != here and len(forks) == 2


def test_a_thread_block_error_reaches_the_caller(no_thresholds):
    def fn(block):
        if block.start > 0:
            raise InputError("block failed")
        return block.stop
    with parallel.using(2), pytest.raises(InputError, match="block failed"):
        with parallel.block_runner(parallel.vertex_blocks(10, work=1)) as run:
            run(fn)


def test_jobs_option_values():
    assert EncoderConfig().jobs is None and from_options(jobs=2).jobs == 2
    for bad in (0, -1, 1.5, True):
        with pytest.raises(OptionError, match="jobs"):
            from_options(jobs=bad)
    assert parallel.resolve_jobs(None) == len(os.sched_getaffinity(0))
    assert parallel.resolve_jobs(3) == 3


def _daemon_jobs(queue) -> None:
    queue.put(parallel.resolve_jobs(None))


def test_a_daemonic_worker_defaults_to_one_job():
    # famc-batch's Dask workers are daemonic: one encode per worker, no pool inside.
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    p = ctx.Process(target=_daemon_jobs, args=(queue,), daemon=True)
    p.start()
    assert queue.get(timeout=30) == 1
    p.join()


_SLOW_ENCODE = textwrap.dedent("""
    import sys, time
    from famc.encoder import parallel, segment_coding
    parallel.POOL_MIN_WORK = 0
    real = segment_coding.segment_candidate
    def slow(model, A, index, cfg, bl):
        open(sys.argv[2], "w").close()          # a worker is coding: interrupt now
        time.sleep(60)
        return real(model, A, index, cfg, bl)
    segment_coding.segment_candidate = slow
    from famc.encoder.cli import main
    sys.exit(main(["--sample", "single_triangle", "--segment-frames", "2", "-q", "--jobs", "2",
                   "-b", sys.argv[1]]))
""")


def test_ctrl_c_during_a_parallel_encode_exits_130_and_leaves_nothing(tmp_path):
    out, marker = tmp_path / "x.famc", tmp_path / "started"
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_ENCODE, str(out), str(marker)],
                            stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 120
    while not marker.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)           # Ctrl-C: the whole foreground group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert b"Traceback" not in err and b"interrupted" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["started"]
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:          # the workers are gone with their parent
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("worker processes left behind")


_TERMINATED_AT_START = textwrap.dedent("""
    import signal
    from famc.encoder import workers
    def parent_only(signum, frame):
        raise RuntimeError("the parent's SIGTERM handler ran in a worker")
    signal.signal(signal.SIGTERM, parent_only)
    for _ in range(30):
        workers._Workers(0, 2).close()      # terminated before they may have set their handlers
""")


def test_a_worker_terminated_as_it_starts_never_runs_the_parents_handler():
    """The stops are held back across the fork until the worker has its own handlers
    (without that, about 1 start in 20 printed the parent's traceback)."""
    done = subprocess.run([sys.executable, "-c", _TERMINATED_AT_START], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr, done.stderr


def test_the_segmentation_sees_the_same_faces_in_any_order():
    # --jobs orders the faces beside the segmentation, which then reads them in the input
    # order (pipeline.build_model): its labels must not depend on the faces' order or
    # rotation, only on the triangles.
    from famc.encoder.mesh_order import order_faces
    s = make_sample(SAMPLE)
    cfg = EncoderConfig().resolved()
    rng = np.random.default_rng(5)
    shuffled = np.roll(s.faces[rng.permutation(len(s.faces))], 1, axis=1)   # order and rotation
    seen = [pipeline._segmentation(pipeline.as_source(s.frames), f, cfg)
            for f in (s.faces, order_faces(s.faces, s.frames.shape[1]), shuffled)]
    assert seen[0][1] > 1
    assert all(np.array_equal(seen[0][0], x[0]) and seen[0][1] == x[1] for x in seen[1:])


def test_the_faces_ordered_beside_the_segmentation_are_the_serial_ones(no_thresholds, monkeypatch):
    # With two jobs order_faces runs on a thread (parallel.alongside): the same stream, and
    # an error of it is raised in place of the segmentation's (the serial order).
    s = make_sample(SAMPLE)
    serial = pipeline.encode_animation(s.frames, s.faces, EncoderConfig(jobs=1))
    threads = []
    real = pipeline.order_faces

    def ordered(*args, **kwargs):
        threads.append(__import__("threading").current_thread().name)
        return real(*args, **kwargs)
    monkeypatch.setattr(pipeline, "order_faces", ordered)
    assert pipeline.encode_animation(s.frames, s.faces, EncoderConfig(jobs=2)).data == serial.data
    assert threads and threads[-1].startswith("famc-jobs")

    def refuses(*args, **kwargs):
        raise InputError("the faces cannot be ordered")

    def fails(*args, **kwargs):
        raise ValueError("the segmentation failed")
    monkeypatch.setattr(pipeline, "order_faces", refuses)
    monkeypatch.setattr(pipeline, "_segmentation", fails)
    for jobs in (1, 2):
        with pytest.raises(InputError, match="cannot be ordered"):
            pipeline.encode_animation(s.frames, s.faces, EncoderConfig(jobs=jobs))


def test_part_statistics_summed_in_ranges_of_parts_are_the_serial_floats(no_thresholds):
    # merging.part_stats splits the parts (never a part's vertices) across the --jobs threads,
    # and reads the rows in place: the floats of group_stats on the gathered vertices.
    from famc.encoder.segmentation.merging import Motion, _part_ranges, part_stats
    from famc.encoder.segmentation.stats import group_stats
    rng = np.random.default_rng(3)
    motion = Motion.from_frames(rng.standard_normal((7, 300, 3)) * 10.0 + 50.0)
    labels = rng.choice([0, 1, 1, 2, 4, 4, 4, 4, 7, 8], size=300)        # uneven, some parts empty
    rows = np.flatnonzero(rng.random(300) < 0.6)
    for r, lab in ((None, labels), (rows, labels[rows])):
        with parallel.using(1):
            serial = part_stats(motion, r, lab, 9)
        with parallel.using(2):
            split = part_stats(motion, r, lab, 9)
        assert len(_part_ranges(lab, 9, 2)) == 2
        sel = np.arange(300) if r is None else r
        gathered = group_stats(motion.x[sel], None, lab, 9, yv=motion.yv[sel])
        for a, b, c in zip(parallel_fields(serial), parallel_fields(split), parallel_fields(gathered)):
            assert a.shape == b.shape == c.shape and np.array_equal(a, b) and np.array_equal(a, c)
    cover = _part_ranges(labels, 9, 3)
    assert cover[0].start == 0 and cover[-1].stop == 9
    assert all(a.stop == b.start for a, b in zip(cover, cover[1:]))


def parallel_fields(st):
    return st.n, st.m, st.mu, st.M, st.N, st.s


@pytest.mark.parametrize("margin", [float("inf"), 0.0])
def test_the_vertex_order_twin_priced_in_a_worker_gives_the_serial_stream(no_thresholds, monkeypatch, margin):
    # vertex_order_choice.choose prices the output-order twin's segment in a forked worker
    # while this process prices the traversal's (workers.in_fork): same choice, same primed
    # segment.  With an infinite margin the segments always take part in the price; with
    # none the payloads decide, and serially a twin losing on them is never priced.
    import famc.encoder.vertex_order_choice as choice
    from famc.conformance.evaluation.variants import grow_charts, split_seams
    s = make_sample(SAMPLE)
    faces = np.asarray(s.faces, dtype=np.int64)
    v = split_seams(s.frames[:16], faces, grow_charts(faces, 10, seed=4))
    where, real = [], choice._priced

    def priced(model, cfg):
        where.append(os.getpid())       # appended in a worker's copy of the list: not seen here
        return real(model, cfg)
    monkeypatch.setattr(choice, "_priced", priced)
    monkeypatch.setattr(choice, "PAYLOAD_MARGIN", margin)
    payloads = []
    real_payload = choice.payload_bits
    monkeypatch.setattr(choice, "payload_bits", lambda m: payloads.append(real_payload(m)) or payloads[-1])
    serial = pipeline.encode_animation(v.frames, v.faces, EncoderConfig(jobs=1))
    own, alt = payloads
    asked = margin > 0 or alt < own
    assert where == ([os.getpid()] if asked else [])     # serially, here, or not at all
    where.clear()
    split = pipeline.encode_animation(v.frames, v.faces, EncoderConfig(jobs=2))
    assert split.data == serial.data
    assert where == []                            # the twin was priced in the worker, not here


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_forked_price_raises_when_asked_and_is_not_waited_for_otherwise(jobs):
    with parallel.using(jobs):
        with pytest.raises(InputError, match="no price"):
            with workers.in_fork(lambda: (_ for _ in ()).throw(InputError("no price")), work=1) as twin:
                twin.result()
        with pytest.raises(ValueError, match="the block failed"):      # before asking: the block's
            with workers.in_fork(lambda: (_ for _ in ()).throw(InputError("no price")), work=1):
                raise ValueError("the block failed first")
        start = time.monotonic()
        with workers.in_fork(lambda: time.sleep(60), work=1) as late:
            pass                                  # never asked: the worker is terminated
        assert time.monotonic() - start < 30
        assert not multiprocessing.active_children()
        with pytest.raises(RuntimeError, match="after its block"):
            late.result()                         # gone, for every number of jobs alike
        with workers.in_fork(os.getpid, work=1) as asked:
            pid = asked.result()
        assert asked.result() == pid              # asked in the block: kept


def test_the_asset_forms_chosen_beside_the_segmentation_are_the_serial_ones(no_thresholds, monkeypatch):
    # With two jobs asset_mesh.coded_surface (the polygons' form and face orders) runs on a
    # thread beside the segmentation, which reads the welded input triangles or the
    # polygons' neighbourhoods instead of the coded triangles: the same stream, searched anew.
    import threading

    from famc.bitstream.surface import Polygons, Surface
    from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams
    from famc.encoder import asset_mesh, mesh_order
    s = make_sample(SAMPLE)
    faces = np.asarray(s.faces, dtype=np.int64)
    v = split_seams(s.frames[:16], faces, grow_charts(faces, 10, seed=4))
    quads = Polygons.from_lists(merge_quads(v.faces, seed=0))
    assert not quads.is_triangles()
    threads, real = [], asset_mesh.coded_surface

    def coded(*args, **kwargs):
        threads.append(threading.current_thread().name)
        return real(*args, **kwargs)
    monkeypatch.setattr(asset_mesh, "coded_surface", coded)
    for tris, surface in ((v.faces, None), (quads.fans()[0], Surface(quads))):
        streams = {}
        for jobs in (1, 2):
            mesh_order._MEMO.clear()
            threads.clear()
            streams[jobs] = pipeline.encode_animation(v.frames, tris, EncoderConfig(jobs=jobs), surface=surface).data
            # the first call builds the model; the vertex-order twin's call reuses its choice
            assert threads[0].startswith("famc-jobs") == (jobs == 2)
        assert streams[1] == streams[2]
