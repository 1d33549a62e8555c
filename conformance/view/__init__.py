"""``famc-view``: a famc stream as a self-contained web page (three.js), beside its original.

* :mod:`.data` — how positions, faces and errors are packed into the page;
* :mod:`.page` and :mod:`.script` — the HTML template and its JavaScript;
* :mod:`.build` — decoding, comparison with the original (KG, RMSE, per-vertex
  errors) and assembly of the page;
* :mod:`.cli` — the ``famc-view`` command line.

The viewer decodes (famc.decoder) and reads and measures originals
(famc.encoder's readers and metrics), which only the conformance package may
do both of (BRIEF §6).  docs/viewer.md describes the page.
"""
from famc.conformance.view.build import build_page
from famc.conformance.view.page import THREE_URL, THREE_VERSION

__all__ = ["build_page", "THREE_URL", "THREE_VERSION"]
