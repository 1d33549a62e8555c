"""Where a famc-encode's peak resident memory is: RSS sampled with the stack that holds it (issue 15, item 3).

    python experiments/memory_peak.py -- -i /tmp/s.obj --cache /tmp/s.pc2 -b /tmp/s.famc --jobs 1

Runs ``famc-encode`` with the given arguments in this process while a thread
samples the resident set (``/proc/self/statm``) every 20 ms; every time the
RSS reaches a new high (by 16 MB or more) it records (and prints on stderr at once) the main thread's famc
frames (function and line).  Prints the highs in order, so the stage and line
that hold the peak, and what it grows from, can be read off.  Linux only.
"""
from __future__ import annotations

import os
import sys
import threading
import time
import traceback


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _famc_stack(frame) -> str:
    """The innermost few frames of the famc package (file:line function), innermost last."""
    rows = [f"{os.path.basename(f.filename)}:{f.lineno} {f.name}"
            for f in traceback.extract_stack(frame) if "famc" in f.filename or "/encoder/" in f.filename
            or "/bitstream/" in f.filename]
    return " < ".join(reversed(rows[-5:]))


def main(argv: list[str]) -> int:
    from famc.encoder.cli import main as encode
    main_id = threading.get_ident()
    highs: list[tuple[float, float, str]] = []
    done = threading.Event()
    start = time.perf_counter()

    def sample() -> None:
        top = 0.0
        while not done.is_set():
            rss = _rss_mb()
            if rss > top + 16:
                top = rss
                frame = sys._current_frames().get(main_id)
                highs.append((time.perf_counter() - start, rss, _famc_stack(frame) if frame else ""))
                print(f"{highs[-1][0]:7.1f} s {rss:7.0f} MB  {highs[-1][2]}", file=sys.stderr, flush=True)
            time.sleep(0.02)

    t = threading.Thread(target=sample, daemon=True)
    t.start()
    try:
        code = encode(argv)
    finally:
        done.set()
        t.join()
    for at, rss, stack in highs:
        print(f"{at:7.1f} s {rss:7.0f} MB  {stack}")
    with open("/proc/self/status") as f:
        print(next(line for line in f if line.startswith("VmHWM")).strip())
    return code or 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[2:] if sys.argv[1:2] == ["--"] else sys.argv[1:]))
