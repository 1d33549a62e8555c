"""The encoder's progress report: one tqdm bar that the long loops advance, stage by stage.

The encode runs nested loops of very different lengths: rate control
(:mod:`famc.encoder.ratecontrol`) runs several encodes, the ``--effort``
search (:mod:`famc.encoder.rdsearch`) codes several candidates in each, and
every encode builds its model (segmentation, transform and skinning fits)
and then codes its segments.  One bar would jump if each loop owned one;
here each loop names its place (:meth:`Progress.within`: "rate control 2/6,
qp 33") and the innermost stage sets the bar (:meth:`Progress.stage`:
"coding segments", 3/10 segment), so the line always says what runs, inside
what.  Non-normative; nothing here changes a bit of the stream.
"""
from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import IO, Iterator

__all__ = ["Progress", "as_progress"]


class Progress:
    """A progress line on ``file`` (standard error), shown only when ``enabled`` and a terminal.

    Without a terminal (a log, a pipe, a batch worker) it draws nothing: tqdm's
    carriage returns would fill the log.  Every method is cheap when disabled.
    """

    def __init__(self, enabled: bool = False, desc: str = "famc-encode", file: IO[str] | None = None,
                 mininterval: float = 0.1) -> None:
        self.file = sys.stderr if file is None else file
        isatty = getattr(self.file, "isatty", None)
        self.enabled = bool(enabled) and callable(isatty) and bool(isatty())
        self.desc, self.mininterval = desc, mininterval      # seconds between redraws
        self._places: list[str] = []
        self._stage, self._step = "", None
        self._bar = None

    def _label(self) -> str:
        return ", ".join([self.desc, *self._places, self._stage]) + (f": {self._step}" if self._step else "")

    def _show(self, total: int | None, unit: str) -> None:
        if not self.enabled:
            return
        # A bar per stage: its count, unit and rate are the stage's own.
        self.close()
        from tqdm import tqdm
        self._bar = tqdm(total=total, desc=self._label(), unit=unit, file=self.file, leave=False,
                         dynamic_ncols=True, mininterval=self.mininterval)

    @contextmanager
    def within(self, place: str) -> Iterator[Progress]:
        """Name the enclosing loop's current step in every stage shown inside the block."""
        self._places.append(place)
        try:
            yield self
        finally:
            self._places.pop()

    def stage(self, name: str, total: int | None = None, unit: str = "step",
              step: str | None = None) -> Progress:
        """Start stage ``name`` of ``total`` ``unit`` (None: a count without a bar), its first
        ``step`` named (e.g. "model", 4 stages, "mesh")."""
        self._stage, self._step = name, step
        self._show(total, unit)
        return self

    def advance(self, n: int = 1, note: str | None = None, step: str | None = None) -> None:
        """``n`` more units of the current stage done; ``note`` (e.g. "KG 0.15 %") is shown
        after the bar, ``step`` names what runs next within the stage."""
        if step is not None:
            self._step = step
        if self._bar is not None:
            if note is not None:
                self._bar.set_postfix_str(note, refresh=False)
            self._bar.update(n)
            if step is not None:            # a new step is worth a redraw, however soon
                self._bar.set_description_str(self._label(), refresh=True)

    def close(self) -> None:
        """Remove the line (``leave=False``): the summary or an error message follows cleanly."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextmanager
def as_progress(progress: bool | Progress | None) -> Iterator[Progress]:
    """``progress`` itself when it is a :class:`Progress` (its owner closes it), else a new one
    (shown when ``progress`` is true and standard error is a terminal), closed on leaving."""
    if isinstance(progress, Progress):
        yield progress
        return
    with Progress(bool(progress)) as own:
        yield own
