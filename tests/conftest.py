"""Shared fixtures: the real test animations of ``../shared/data``."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

# The repository sits beside ``shared/`` (developers' work tree and CI's clone).
_ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = Path(os.environ.get("FAMC_SHARED_DATA", _ROOT.parent / "shared" / "data"))
SEQUENCES = ("chicken", "cow", "dance", "horse-gallop")


def shared_sequence(name: str) -> tuple[Path, Path]:
    """Paths of ``name``'s OBJ and PC2, or skip the test with the reason."""
    obj, pc2 = SHARED_DATA / f"{name}.obj", SHARED_DATA / f"{name}.pc2"
    if not (obj.is_file() and pc2.is_file()):
        pytest.skip(f"test animation {name!r} not found in {SHARED_DATA} "
                    "(set FAMC_SHARED_DATA to the folder holding chicken.obj etc.)")
    return obj, pc2


@pytest.fixture
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared test data not found at {SHARED_DATA}")
    return SHARED_DATA


# CI runs derandomised so that a red run can be reproduced; numba's first call
# compiles, so per-example deadlines would only measure the JIT.
from hypothesis import settings  # noqa: E402

settings.register_profile("famc", deadline=None)
settings.register_profile("ci", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else "famc")


def pytest_configure(config: pytest.Config) -> None:
    """Before xdist starts its workers, compile the common kernels once (tests/numba_warmup.py).

    Each worker would otherwise compile the same encoder and decoder kernels for itself on
    a cold cache (about 160 s of CPU each, and the Asset tests about 50 s more).  Three
    processes on the two cores fill the cache, each with its own part; on a warm cache they only load it (about 2 s).  Only the xdist
    controller does this, and FAMC_NO_WARMUP=1 skips it; its outcome is not checked (a
    failure only leaves the compilation to the tests, which report any real error).
    """
    if hasattr(config, "workerinput") or os.environ.get("FAMC_NO_WARMUP"):
        return
    if not getattr(config.option, "numprocesses", None) or getattr(config.option, "dist", "no") == "no":
        return
    script = Path(__file__).with_name("numba_warmup.py")
    jobs = [subprocess.Popen([sys.executable, str(script), part], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL) for part in ("encode", "asset", "decode")]
    for job in jobs:
        try:
            job.wait(timeout=900)
        except subprocess.TimeoutExpired:
            job.kill()
            job.wait()
