"""``famc-batch``: a library of animations encoded as tasks on Dask distributed.

Each animation of the batch is one task: a worker reads it, encodes it
exactly as ``famc-encode`` would with the same options (the same reader,
configuration and pipeline), writes ``DIR/BASE.famc`` atomically and sends
back what the results table records.  The pieces:

* :mod:`.inputs` — which animations the command line names (folders, globs,
  CSV manifests with per-file options);
* :mod:`.options` — famc-encode's own options, copied from its parser, and a
  manifest row's overrides;
* :mod:`.task` — the work of one task, the only code the workers run;
* :mod:`.cli` — planning, the output checks, scheduling on a ``LocalCluster``
  or a running scheduler, the progress bar and the results CSV.

Dask is the optional extra ``famc[batch]``; nothing here imports it at module
level, so the encoder installs and imports without it.
"""
from __future__ import annotations

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """``famc-batch`` (see :func:`famc.encoder.batch.cli.main`)."""
    from famc.encoder.batch.cli import main as _main
    return _main(argv)
