"""Shared fixtures: the real test animations of ``../shared/data``."""
from __future__ import annotations

import os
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
