"""Frame rates of the encoder's inputs: what a file records, what ``--fps`` says, the default.

The stream's sequence header holds one frame rate (``time_scale /
num_units_in_frame``; famc writes ``round(fps · 1000) / 1000``) and no start
time.  Where the rate comes from:

* ``--fps F`` (``encode(fps=F)``, ``read_animation(fps=F)``): ``F``; the
  file's own timing fields are then not read at all, so a cache with broken
  times can still be encoded;
* an MDD cache: its frame times (evenly spaced, increasing; see
  :func:`famc.encoder.formats.mdd.mdd_timing`);
* a PC2 cache: PC2 counts in frames of the scene it is played in and records
  no frames per second: ``sampleRate`` is the number of scene frames between
  samples (1.0: every frame; Blender's exporter and 3ds Max's PointCache2
  define it so).  A sample rate of 1 gives no rate; any other gives
  ``DEFAULT_FPS / sampleRate`` (a scene at the default rate assumed);
* nothing (OBJ, OBJ sequences, a PC2 with ``sampleRate`` 1): no rate is
  written to the stream and every output then uses :data:`DEFAULT_FPS`.

Timing that is no timing (a PC2 ``sampleRate`` <= 0, MDD times that do not
increase evenly, NaN) is refused by ``famc-encode``
(``read_animation(check_timing=True)``) with a one-line message naming the
file; readers that only need the positions get no rate instead.  A file's
first frame number (PC2 ``startFrame``, the first MDD time × fps) has no
place in the stream: decoded frames are numbered from 0.
"""
from __future__ import annotations

import math

from famc.encoder.errors import OptionError

__all__ = ["DEFAULT_FPS", "MIN_FPS", "MAX_FPS", "check_fps"]

#: Frames per second of an animation whose files record no rate (the decoder's outputs too).
DEFAULT_FPS = 25.0
#: Rates famc accepts: ``round(fps · 1000)`` must fit the header's 32-bit ``time_scale`` (>= 1).
MIN_FPS, MAX_FPS = 1e-3, 1e6


def check_fps(value: object, what: str = "fps") -> float:
    """``value`` as a frame rate in ``MIN_FPS..MAX_FPS`` frames per second, else :class:`OptionError`.

    ``what`` names the option in the message (``--fps``, ``fps``).
    """
    if isinstance(value, bool):
        rate = math.nan
    else:
        try:
            rate = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            rate = math.nan
    if not (math.isfinite(rate) and MIN_FPS <= rate <= MAX_FPS):
        raise OptionError(f"{what} must be a frame rate in {MIN_FPS:g}..{MAX_FPS:.0f} frames per "
                          f"second, got {value!r}")
    return rate

