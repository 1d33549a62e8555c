"""``famc-batch``: encode a library of animations as tasks on Dask distributed.

Plan (in this process): find the animations, resolve each one's options to a
configuration, and check every output before any work — no stream may be an
input (of any animation of the batch), no two animations may share a stream,
and the results CSV may be neither.  A problem with one animation fails that
animation only.  Then the tasks run on a ``LocalCluster`` of this machine (or
on the scheduler of ``--scheduler``), each retried when its worker dies or it
raises something other than a data error; the results CSV is written once
all have finished, and the exit code is 1 when any animation failed.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import io
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, fields

from famc.bitstream.errors import FamcError
from famc.encoder.batch.inputs import BatchError, Job, discover, job_files
from famc.encoder.batch.options import EncoderOptions, add_encoder_options, frame_rate
from famc.encoder.batch.task import Outcome, Task, encode_task

__all__ = ["COLUMNS", "build_parser", "main", "plan", "run_tasks", "write_results"]

#: The results CSV's columns (kg in percent, encode_s in seconds).
COLUMNS = ("input", "cache", "stream", "status", *(f.name for f in fields(Outcome)))
DEFAULT_CSV = "famc-batch.csv"
WARMUP_SAMPLE = "articulated_chain"    # its encode compiles all but one of the kernels (measured)


def build_parser() -> tuple[argparse.ArgumentParser, EncoderOptions]:
    """famc-batch's parser and the famc-encode options copied into it."""
    p = argparse.ArgumentParser(
        prog="famc-batch", description="Encode many animations into famc streams as tasks on "
        "Dask distributed (pip install 'famc[batch]').",
        epilog="Each stream equals the one famc-encode writes for the same input and options. "
               "With --scheduler, the workers must have famc installed and see the inputs and "
               "--out at the same paths (a shared file system); start them with Dask's "
               "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_ unset (it costs "
               "famc's encodes 20x the page faults), as the LocalCluster does.")
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="a folder (each BASE.obj with BASE.pc2 or BASE.mdd beside it, and each "
                        "sub-folder of OBJ frames, is one animation), a quoted glob ('lib/*.pc2'), "
                        "one input as famc-encode takes it, or a CSV manifest (columns input, "
                        "cache, output and encoder options by long name)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder of the streams DIR/BASE.famc "
                   "(created if missing)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler "
                   "(tcp://host:8786); default: a LocalCluster on 127.0.0.1")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes of the LocalCluster (default: the cores available)")
    p.add_argument("--retries", type=int, default=2, metavar="N",
                   help="tries again a task whose worker died or that raised other than a data "
                        "error (default 2); a corrupt input is reported at once")
    p.add_argument("--split-segments", choices=("auto", "always", "never"), default="auto",
                   help="code one animation's segments as tasks across the workers once its model "
                        "is built (in this process): always, never, or auto (default): a point "
                        "cache of at least 10 M vertex-frames that alone would outlast the batch's "
                        "share of a worker; never with --target-kg/--target-rmse or --effort")
    p.add_argument("--csv", metavar="PATH", help=f"results table (default DIR/{DEFAULT_CSV})")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, notes or summary")
    return p, add_encoder_options(p)


def _failed(job: Job, error: str) -> dict[str, object]:
    return _row(job, Outcome(error=error))


def _row(job: Job, outcome: Outcome) -> dict[str, object]:
    """The CSV row of ``job``: as the command line named it, with the task's figures."""
    return {"input": job.input, "cache": job.cache or "", "stream": job.output,
            "status": "ok" if outcome.ok else "failed", **asdict(outcome)}


def _file_key(path: str) -> object:
    """What names one file: (device, inode) when it exists (links resolved), else its real path."""
    with contextlib.suppress(OSError):
        st = os.stat(path)
        return st.st_dev, st.st_ino
    return os.path.normcase(os.path.realpath(path))


def _task(job: Job, files: list[str], args: argparse.Namespace, options: EncoderOptions,
          inputs: set[object], claimed: dict[object, str]) -> Task:
    """``job``'s task once its options and its stream are checked (FamcError otherwise)."""
    from famc.bitstream.fileio import OutputError, check_paths
    ns = options.namespace(args, job.options, job.base)
    config, target = options.config(ns)
    check_paths([job.output], [*files, ns.config])
    key = _file_key(job.output)
    if key in inputs:
        raise OutputError(f"stream {job.output!r} is an input of the batch; choose another --out "
                          "or output name so no input is overwritten")
    if key in claimed:
        raise OutputError(f"stream {job.output!r} is also the stream of {claimed[key]}; give each "
                          "animation its own name (a manifest's output column)")
    claimed[key] = job.name
    cache = os.path.abspath(job.cache) if job.cache else None
    return Task(os.path.abspath(job.input), cache, os.path.abspath(job.output), config, target,
                frame_rate(ns))


def plan(jobs: list[Job], args: argparse.Namespace, options: EncoderOptions,
         csv_path: str) -> tuple[dict[int, Task], dict[int, dict[str, object]]]:
    """The tasks of the jobs that can run and the failed rows of the others (by job index).

    Raises :class:`OutputError` when the results CSV cannot be written or would
    replace an input or a stream: that stops the batch before any work.
    """
    from famc.bitstream.fileio import OutputError, check_output
    from famc.bitstream.tool import one_line
    rows: dict[int, dict[str, object]] = {}
    files: dict[int, list[str]] = {}
    for i, job in enumerate(jobs):
        try:
            if job.error:
                raise BatchError(job.error)
            files[i] = job_files(job)
        except FamcError as exc:
            rows[i] = _failed(job, one_line(exc))
    # Keys, not check_paths over every pair: a library of thousands of sequences has
    # hundreds of thousands of files.
    inputs = {_file_key(f) for names in files.values() for f in names}
    claimed: dict[object, str] = {}
    tasks: dict[int, Task] = {}
    for i, names in files.items():
        try:
            tasks[i] = _task(jobs[i], names, args, options, inputs, claimed)
        except FamcError as exc:
            rows[i] = _failed(jobs[i], one_line(exc))
    check_output(csv_path)
    if _file_key(csv_path) in inputs or _file_key(csv_path) in claimed:
        raise OutputError(f"results table {csv_path!r} is an input or a stream of the batch; "
                          "choose another --csv")
    return tasks, rows


def cores() -> int:
    """The cores this process may run on (the default number of LocalCluster workers)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[object]:
    """A Dask client of ``scheduler``, or of a LocalCluster of ``workers`` processes on loopback."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise BatchError("famc-batch runs on Dask distributed, which is not installed: "
                         "pip install 'famc[batch]'") from None
    if scheduler:
        with Client(scheduler) as client:
            yield client
        return
    # One thread per process: most of an encode holds the GIL (Python, and numba kernels
    # compiled without nogil), so two threads of one process would not use two cores.
    # Loopback only and no dashboard: nothing of the batch is reachable from the network.
    # The scheduler's HTTP server (health, metrics) starts even without a dashboard, on
    # port 8787 unless told otherwise: any free port, so batches and clusters never clash.
    with _cluster_config(), \
            LocalCluster(n_workers=workers or cores(), threads_per_worker=1, processes=True,
                         host="127.0.0.1", dashboard_address=None,
                         scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cluster, \
            Client(cluster) as client:
        yield client


def _cluster_config() -> contextlib.AbstractContextManager:
    """Dask configuration of the LocalCluster's nannies and workers, for long CPU-bound tasks.

    * Dask sets MALLOC_TRIM_THRESHOLD_=65536 in its workers to hand memory back
      to the system; that also turns off glibc's adaptive mmap threshold, so
      every large numpy temporary of an encode is mapped and faulted in afresh
      (measured on chicken: 20x the page faults, 5x the system time).  Workers
      started by hand for --scheduler should leave it unset too.
    * Its monitors (statistical profiler every 10 ms, event-loop tick 20 ms,
      system monitor 500 ms, memory 100 ms) cost an idle 2-worker cluster 8 %
      of a core, 2 % at the intervals below; nothing shows their data here.
    """
    import dask
    return dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                            "distributed.worker.profile.enabled": False,
                            "distributed.admin.tick.interval": "200ms",
                            "distributed.admin.system-monitor.interval": "2s",
                            "distributed.worker.memory.monitor-interval": "500ms"})


def _outcome(future: object, retries: int) -> Outcome:
    """A finished future's outcome; an error after the retries (or a cancellation) as a failure."""
    from famc.bitstream.tool import one_line
    if future.status == "finished":
        return future.result()
    if future.status == "error":
        exc = future.exception()
        return Outcome(error=f"failed {retries + 1} time(s): {type(exc).__name__}: {one_line(exc)}")
    return Outcome(error=f"task {future.status} (scheduler or workers lost?)")


def run_tasks(client: object, tasks: dict[int, Task], *, retries: int = 2, progress: bool = False,
              report: Callable[[int, Outcome], None] = lambda i, o: None,
              fn: Callable[[Task], Outcome] = encode_task) -> dict[int, Outcome]:
    """Run ``fn`` on every task through ``client``; each outcome as it arrives, by task index.

    A task that raises (or whose worker dies) is retried ``retries`` times;
    ``report(index, outcome)`` is called as each one finishes, in completion order.
    """
    from distributed import as_completed
    from tqdm import tqdm
    futures = {client.submit(fn, task, retries=retries, pure=False): i for i, task in tasks.items()}
    outcomes: dict[int, Outcome] = {}
    with tqdm(total=len(futures), desc="famc-batch", unit="clip", disable=not progress,
              file=sys.stderr) as bar:
        for future in as_completed(futures):
            index = futures[future]
            outcomes[index] = _outcome(future, retries)
            future.release()             # the scheduler forgets it: thousands of clips, bounded memory
            bar.update(1)
            report(index, outcomes[index])
    return outcomes


def warm_up(config: object) -> float:
    """Encode a small sample in this process; its seconds.

    numba compiles the kernels on first use and caches them on disk; done once
    here, the LocalCluster's workers load them (their first task takes 1-4 s
    more, measured) instead of each compiling them (45-110 s each on a cold
    cache on this 2-core machine, benchmarks/batch.py).
    """
    from famc.encoder.pipeline import encode_animation
    from famc.encoder.samples import make_sample
    start = time.perf_counter()
    sample = make_sample(WARMUP_SAMPLE)
    with contextlib.suppress(FamcError):       # only an optimisation: the tasks report real errors
        encode_animation(sample.frames, sample.faces, config)
    return time.perf_counter() - start


class _Background:
    """A call run in a daemon thread (Ctrl-C is not held up by it); ``result()`` joins it."""

    def __init__(self, fn: Callable[..., object], *args: object) -> None:
        self._value: object = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(fn, args), daemon=True)
        self._thread.start()

    def _run(self, fn: Callable[..., object], args: tuple) -> None:
        try:
            self._value = fn(*args)
        except BaseException as exc:        # handed to the caller of result()
            self._error = exc

    def result(self) -> object:
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value


def encode_all(jobs: list[Job], tasks: dict[int, Task], args: argparse.Namespace) -> dict[int, Outcome]:
    """Run the tasks on the cluster of ``args`` (warming numba's cache first for a LocalCluster)."""
    from tqdm import tqdm

    def report(i: int, outcome: Outcome) -> None:
        if not outcome.ok:
            tqdm.write(f"famc-batch: {jobs[i].name}: {outcome.error}", file=sys.stderr)
    # The warm-up runs while the LocalCluster starts (both take seconds); the tasks are
    # submitted only once it is done, so the workers load what it compiled.
    warm = None if args.scheduler else _Background(warm_up, next(iter(tasks.values())).config)
    with dask_client(args.scheduler, args.workers) as client:
        if warm is not None:
            warm.result()
        split = split_jobs(tasks, args.split_segments, len(client.scheduler_info()["workers"]))
        whole = {i: t for i, t in tasks.items() if i not in split}
        # The split animations' models are built here while the workers code the other clips.
        apart = _Background(_encode_split, client, {i: tasks[i] for i in split}, args,
                            report, not args.quiet and not whole)
        outcomes = run_tasks(client, whole, retries=args.retries, progress=not args.quiet,
                             report=report) if whole else {}
        outcomes.update(apart.result())
        return outcomes


def split_jobs(tasks: dict[int, Task], mode: str, workers: int) -> set[int]:
    """The tasks whose segments are coded across the workers (``--split-segments``).

    Only a plain encode splits: rate control and ``--effort`` code several trials.
    """
    from famc.encoder.batch.split import cache_work, should_split
    plain = {i for i, t in tasks.items() if t.target is None and t.config.effort == 0}
    if mode == "never" or not plain:
        return set()
    if mode == "always":
        return plain
    work = {i: cache_work(t.cache) for i, t in tasks.items()}
    total = sum(work.values())
    return {i for i in plain if should_split(work[i], total, workers)}


def _encode_split(client: object, tasks: dict[int, Task], args: argparse.Namespace,
                  report: Callable[[int, Outcome], None], progress: bool) -> dict[int, Outcome]:
    """The split tasks one after the other, each encoded here with its segments on the workers.

    An error other than a data error (a segment task that failed after its retries, the
    scheduler lost) fails that animation only, as run_tasks reports a failed task.
    """
    from famc.bitstream.tool import one_line
    from famc.encoder.batch.split import DaskSegments
    from famc.encoder.batch.task import encode_task
    outcomes = {}
    for i, task in tasks.items():
        try:
            outcome = encode_task(task, DaskSegments(client, retries=args.retries), progress=progress)
        except Exception as exc:        # noqa: BLE001 — one failed input never stops the rest
            outcome = Outcome(error=f"split across the workers, failed: {type(exc).__name__}: "
                                    f"{one_line(exc)}")
        outcomes[i] = outcome
        report(i, outcome)
    return outcomes


def _cell(name: str, value: object) -> str:
    formats = {"bpvf": "{:.4f}", "kg": "{:.5g}", "encode_s": "{:.3f}"}
    if value is None:
        return ""
    return formats[name].format(value) if name in formats else str(value)


def write_results(path: str, rows: list[dict[str, object]]) -> None:
    """The results table, written atomically (``\\n`` line ends on every platform)."""
    from famc.bitstream.fileio import atomic_write
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(COLUMNS)
    writer.writerows([_cell(c, row.get(c)) for c in COLUMNS] for row in rows)
    with atomic_write(path, "w") as f:
        f.write(text.getvalue())


def _summary(rows: list[dict[str, object]], csv_path: str, seconds: float,
             say: Callable[[str], None]) -> int:
    """Print the batch's one-line summary; BatchError (exit 1) when any animation failed."""
    failed = [r for r in rows if r["status"] != "ok"]
    done = len(rows) - len(failed)
    size = sum(int(r["bytes"]) for r in rows if r["status"] == "ok")
    say(f"{done} of {len(rows)} animation(s) encoded, {size} bytes, {seconds:.1f} s; "
        f"results in {csv_path}")
    if failed:
        first = failed[0]
        raise BatchError(f"{len(failed)} of {len(rows)} input(s) failed (first: {first['input']}: "
                         f"{first['error']}); the others are written; every row is in {csv_path}")
    return 0


def batch(args: argparse.Namespace, options: EncoderOptions) -> int:
    """The body of famc-batch once its command line is parsed; the exit code."""
    say = (lambda m: None) if args.quiet else (lambda m: print(f"famc-batch: {m}", file=sys.stderr))
    os.makedirs(args.out, exist_ok=True)
    csv_path = args.csv or os.path.join(args.out, DEFAULT_CSV)
    jobs, notes = discover(args.inputs, args.out, options.keys)
    for note in notes:
        say(f"note: {note}")
    if not jobs:
        raise BatchError(f"no animation found in {', '.join(args.inputs)}")
    tasks, rows = plan(jobs, args, options, csv_path)
    for i, row in sorted(rows.items()):
        print(f"famc-batch: {jobs[i].name}: {row['error']}", file=sys.stderr)
    start = time.perf_counter()
    if tasks:
        outcomes = encode_all(jobs, tasks, args)
        rows.update({i: _row(jobs[i], o) for i, o in outcomes.items()})
    ordered = [rows[i] for i in range(len(jobs))]
    write_results(csv_path, ordered)
    return _summary(ordered, csv_path, time.perf_counter() - start, say)


def main(argv: list[str] | None = None) -> int:
    """``famc-batch INPUTS... --out DIR [--scheduler ADDRESS] [encoder options]``."""
    parser, options = build_parser()
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        parser.error("--workers must be at least 1")
    if args.retries < 0:
        parser.error("--retries must be 0 or more")
    if args.scheduler and args.workers:
        parser.error("--workers sizes the LocalCluster; a --scheduler has workers of its own")
    from famc.bitstream.tool import run
    return run("famc-batch", lambda: batch(args, options))


if __name__ == "__main__":
    sys.exit(main())
