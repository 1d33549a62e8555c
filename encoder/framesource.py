"""Frame sources: the animation read a block of frames at a time (issue 15, item 3).

A long capture (10k vertices × 5000 frames is 600 MB as float32, 1.2 GB as
float64) need not be in memory to be encoded: every stage of the pipeline
reads the frames it needs through a :class:`FrameSource`, which hands out
float64 blocks ``source[a:b]`` (the values an in-memory float64 copy would
hold, so every stage computes exactly what it computes on that copy):

* :class:`ArrayFrames`: an array already in memory;
* :class:`CacheFrames`: a PC2/MDD point cache on disk, memory-mapped one block
  at a time (the mapping is dropped after each read, so the pages read do not
  stay in the process's resident set);
* :class:`ColumnFrames`: a subset of the vertices of another source (the
  coded vertices of an Asset-profile layout);
* :class:`GridFrames`: another source mapped to grid units, ``(x − origin) / step``.

Only the first axis (frames) is ever sliced by the readers; ``source[a:b, cols]``
reads the frames a block at a time and keeps the columns ``cols``.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import mmap
import os

import numpy as np

__all__ = ["FrameSource", "ArrayFrames", "CacheFrames", "ColumnFrames", "GridFrames", "as_source",
           "is_source", "block_frames", "BLOCK_VALUES", "release_freed_memory"]

#: float64 values of one block that :meth:`FrameSource.blocks` hands out (32 MB).
BLOCK_VALUES = 1 << 22


def block_frames(V: int, values: int | None = None) -> int:
    """Frames per block of at most ``values`` coordinates (default :data:`BLOCK_VALUES`; at
    least one frame)."""
    return max(1, (values or BLOCK_VALUES) // max(1, 3 * V))


class FrameSource:
    """F frames of V vertex positions, read as float64 blocks (module docstring)."""

    ndim = 3

    def __init__(self, num_frames: int, num_vertices: int) -> None:
        self.shape = (int(num_frames), int(num_vertices), 3)

    def __len__(self) -> int:
        return self.shape[0]

    def read(self, first: int, end: int) -> np.ndarray:
        """Frames ``first..end-1`` as a (n, V, 3) float64 array (not to be modified)."""
        raise NotImplementedError

    def __getitem__(self, key):
        rest = ()
        if isinstance(key, tuple):
            key, rest = key[0], key[1:]
        if isinstance(key, (int, np.integer)):
            t = int(key) + (self.shape[0] if key < 0 else 0)
            if not 0 <= t < self.shape[0]:
                raise IndexError(f"frame {key} of {self.shape[0]}")
            return self.read(t, t + 1)[(0,) + rest]
        if not isinstance(key, slice):
            raise TypeError(f"a frame source is indexed by frames (an int or a slice), not {key!r}")
        first, end, step = key.indices(self.shape[0])
        if step != 1:
            raise TypeError("a frame source reads contiguous frames only (slice step 1)")
        end = max(first, end)
        if not rest:
            return self.read(first, end)
        parts = [self.read(a, b)[(slice(None),) + rest] for a, b, in self._ranges(first, end)]
        return np.concatenate(parts) if parts else self.read(first, first)[(slice(None),) + rest]

    def _ranges(self, first: int, end: int, values: int | None = None):
        step = block_frames(self.shape[1], values)
        for a in range(first, end, step):
            yield a, min(end, a + step)

    def read_stored(self, first: int, end: int) -> np.ndarray:
        """Frames ``first..end-1`` in the type they are stored in (what the input holds)."""
        return self.read(first, end)

    def blocks(self, values: int | None = None, stored: bool = False):
        """``(first, end, block)`` over every frame, blocks of at most ``values`` coordinates
        (default :data:`BLOCK_VALUES`), float64 or, with ``stored``, as :meth:`read_stored`."""
        read = self.read_stored if stored else self.read
        for a, b in self._ranges(0, self.shape[0], values):
            yield a, b, read(a, b)

    def take_frames(self, indices: np.ndarray) -> np.ndarray:
        """The (len(indices), V, 3) float64 frames ``indices`` (increasing), read one by one."""
        out = np.empty((len(indices),) + self.shape[1:])
        for i, t in enumerate(indices):
            out[i] = self.read(int(t), int(t) + 1)[0]
        return out

    def materialise(self) -> np.ndarray:
        """Every frame in one (F, V, 3) float64 array (for the stages that need them all)."""
        return self.read(0, self.shape[0])

    def abs_max(self) -> float:
        """``max |x|`` over every coordinate of every frame (0 for no frames)."""
        return max((float(np.abs(b).max(initial=0.0)) for _, _, b in self.blocks()), default=0.0)


class ArrayFrames(FrameSource):
    """An (F, V, 3) array in memory as a source (float64 blocks, views when it is float64)."""

    def __init__(self, array: np.ndarray) -> None:
        super().__init__(array.shape[0], array.shape[1])
        self.array = array

    def read(self, first: int, end: int) -> np.ndarray:
        return np.asarray(self.array[first:end], dtype=np.float64)

    def read_stored(self, first: int, end: int) -> np.ndarray:
        return np.asarray(self.array[first:end])

    def materialise(self) -> np.ndarray:
        return np.asarray(self.array, dtype=np.float64)


class CacheFrames(FrameSource):
    """Frames stored as binary32 on disk (PC2: little endian, MDD: big endian), F × V × 3 in
    frame order from byte ``offset`` of ``path``; the size was checked by the reader."""

    def __init__(self, path: str | os.PathLike, offset: int, num_frames: int, num_vertices: int,
                 dtype: str) -> None:
        super().__init__(num_frames, num_vertices)
        self.path, self.offset, self.dtype = os.fspath(path), int(offset), np.dtype(dtype)

    def read(self, first: int, end: int) -> np.ndarray:
        return self._mapped(first, end, np.float64)

    def read_stored(self, first: int, end: int) -> np.ndarray:
        """The binary32 values of frames ``first..end-1`` (native byte order)."""
        return self._mapped(first, end, np.float32)

    def _mapped(self, first: int, end: int, dtype: type) -> np.ndarray:
        """Frames ``first..end-1`` converted to ``dtype`` straight from the mapping."""
        V = self.shape[1]
        n = end - first
        if n <= 0:
            return np.empty((0, V, 3), dtype=dtype)
        # A mapping per block, closed at once: the pages read leave the resident set with it.
        start = self.offset + 12 * V * first
        aligned = start - start % mmap.ALLOCATIONGRANULARITY
        with open(self.path, "rb") as f, mmap.mmap(f.fileno(), start - aligned + 12 * V * n,
                                                   access=mmap.ACCESS_READ, offset=aligned) as m:
            view = np.frombuffer(m, dtype=self.dtype, count=3 * V * n, offset=start - aligned)
            out = view.reshape(n, V, 3).astype(dtype)
            del view                    # the mapping cannot close while an array exports it
        return out


class ColumnFrames(FrameSource):
    """The vertices ``columns`` of another source (e.g. the coded vertices of a layout)."""

    def __init__(self, source: FrameSource, columns: np.ndarray) -> None:
        super().__init__(source.shape[0], len(columns))
        self.source, self.columns = source, np.asarray(columns)

    def read(self, first: int, end: int) -> np.ndarray:
        return self.source.read(first, end)[:, self.columns]


class GridFrames(FrameSource):
    """``(x − origin) / step`` of another source: the positions in grid units (float64).

    The last block read is kept, since the segment coder reads a segment's
    frames several times (one per transform precision it tries).
    """

    def __init__(self, source: FrameSource, origin: np.ndarray, step: float) -> None:
        super().__init__(source.shape[0], source.shape[1])
        self.source, self.origin, self.step = source, origin, step
        self._last: tuple[int, int, np.ndarray] | None = None

    def read(self, first: int, end: int) -> np.ndarray:
        last = self._last
        if last is not None and last[0] == first and last[1] == end:
            return last[2]
        block = self.source.read(first, end)
        if block.flags.owndata and block.flags.writeable:     # a fresh copy: mapped in place
            np.subtract(block, self.origin, out=block)
            np.divide(block, self.step, out=block)
        else:                                                 # a view of the caller's array
            block = (block - self.origin) / self.step
        block.flags.writeable = False
        self._last = (first, end, block)
        return block

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_last"] = None
        return state


def is_source(frames: object) -> bool:
    """True for a :class:`FrameSource` (as opposed to an array of frames)."""
    return isinstance(frames, FrameSource)


def as_source(frames: object) -> FrameSource:
    """``frames`` as a :class:`FrameSource` (an array is wrapped, a source returned as it is)."""
    return frames if is_source(frames) else ArrayFrames(np.asarray(frames))


def _trim() -> object:
    """glibc's ``malloc_trim``, or None where there is none (macOS, musl, Windows)."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        trim = libc.malloc_trim
    except (OSError, AttributeError):
        return None
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    return trim


_MALLOC_TRIM = _trim()


def release_freed_memory() -> None:
    """Give the pages of freed arrays back to the system (glibc ``malloc_trim(0)``; no-op elsewhere).

    glibc raises its mmap threshold to the size of the largest block freed, up
    to 32 MB, so after the first stage the blocks of about 32 MB every stage
    works in come from the heap, and freed ones stay in the resident set:
    the peak then adds up the stages instead of being the largest of them.
    The encoder calls this between stages and segments; values are untouched.
    """
    if _MALLOC_TRIM is not None:
        _MALLOC_TRIM(0)
