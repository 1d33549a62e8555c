"""The ``famc-view`` page: one self-contained HTML file around the packed data.

Everything but three.js is inside the file: styles, the script
(:mod:`famc.conformance.view.script`), the data (a ``<script
type="application/json">`` block), the caption and the colour legend.
three.js is imported as an ES module through an import map from
``three_url``, the root of an npm ``three`` package (``build/three.module.js``
and ``examples/jsm/``): the public CDN by default, a local copy for offline
use.  A classic script installed before the module catches every error
(``window.onerror``, unhandled rejections, a module that fails to load) and
shows it on the page and in the title, so that a headless browser's
``--dump-dom`` reveals it.
"""
from __future__ import annotations

import html
import json

from famc.conformance.view.script import SCRIPT

__all__ = ["THREE_VERSION", "THREE_URL", "render_page", "legend_html", "import_base"]

#: The three.js release the page is written and tested against (r187).
THREE_VERSION = "0.187.0"
#: Default ``--three-url``: that release on the jsDelivr CDN (npm mirror).
THREE_URL = f"https://cdn.jsdelivr.net/npm/three@{THREE_VERSION}"

_STYLE = """
html, body { margin: 0; height: 100%; background: #202020; color: #ddd;
  font: 13px/1.4 system-ui, sans-serif; }
body { display: flex; flex-direction: column; }
#view { flex: 1; position: relative; min-height: 0; }
#canvas { display: block; width: 100%; height: 100%; touch-action: none; }
.label { position: absolute; top: 6px; padding: 1px 6px; background: rgba(0,0,0,.55); pointer-events: none; }
#legend { position: absolute; right: 10px; bottom: 10px; padding: 4px 6px; background: rgba(0,0,0,.55);
  pointer-events: none; }
#legend .ramp { width: 220px; height: 10px; }
#legend .ticks { display: flex; justify-content: space-between; }
#bar { display: flex; gap: 10px; align-items: center; padding: 5px 8px; background: #2b2b2b; flex-wrap: wrap; }
#slider { flex: 1; min-width: 120px; }
#fps { width: 4.5em; }
#caption { padding: 3px 8px 5px; background: #262626; }
#errors { color: #ff7070; margin: 0; padding: 0 8px; white-space: pre-wrap; }
"""

# Runs before the module: every failure ends in the title and in #errors.
_CATCH = """
window.famcFail = (message) => {
  document.body.dataset.state = 'error';
  document.title = 'famc-view: error: ' + message;
  document.getElementById('errors').textContent += message + '\\n';
};
// A module that cannot be fetched fires 'error' on its <script>, with no message: name three.js's URL.
const threeUrl = () => JSON.parse(document.querySelector('script[type=importmap]').textContent).imports.three;
window.addEventListener('error', (e) => {
  const t = e.target;
  window.famcFail(t && t !== window && t.tagName
    ? 'cannot load ' + (t.src || 'three.js from ' + threeUrl()) + ' (is --three-url right?)'
    : (e.message || String(e.error)));
}, true);
window.addEventListener('unhandledrejection', (e) => window.famcFail(String(e.reason)));
if (!('DecompressionStream' in window)) window.famcFail('this browser has no DecompressionStream');
"""


def _script_json(value: object) -> str:
    """JSON that can sit inside a ``<script>`` element: no ``</script>`` or ``<!--`` in it."""
    return json.dumps(value, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")


def legend_html(colormap: list[list[int]], ticks: list[str], label: str) -> str:
    """The colour ramp with its value ticks (the same sRGB colours as the heat map)."""
    stops = ", ".join(f"rgb({r},{g},{b}) {100 * i / (len(colormap) - 1):.1f}%"
                      for i, (r, g, b) in enumerate(colormap) if i % 16 == 0 or i == len(colormap) - 1)
    spans = "".join(f"<span>{html.escape(t)}</span>" for t in ticks)
    return (f'<div id="legend"><div>{html.escape(label)}</div>'
            f'<div class="ramp" style="background: linear-gradient(to right, {stops})"></div>'
            f'<div class="ticks">{spans}</div></div>')


def import_base(three_url: str) -> str:
    """``three_url`` as an import-map address: a relative path must start with ``./`` or ``../``."""
    base = three_url.rstrip("/") or "."
    if "://" in base or base.startswith(("/", "./", "../")) or base == ".":
        return base
    return "./" + base


def render_page(data: dict, title: str, caption: str, three_url: str, labels: list[str],
                legend: str = "") -> str:
    """The page: ``data`` as :mod:`script` reads it, one ``labels`` entry per viewport."""
    base = import_base(three_url)
    imports = {"imports": {"three": f"{base}/build/three.module.js", "three/addons/": f"{base}/examples/jsm/"}}
    width = 100 / len(labels)
    tags = "".join(f'<div class="label" style="left: calc({i * width:.4f}% + 6px)">{html.escape(text)}</div>'
                   for i, text in enumerate(labels))
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="famc-view">
<title>{html.escape(title)}</title>
<link rel="icon" href="data:,">
<style>{_STYLE}</style>
<script type="importmap">{_script_json(imports)}</script>
</head>
<body data-state="loading">
<script>{_CATCH}</script>
<div id="view"><canvas id="canvas"></canvas>{tags}{legend}</div>
<div id="bar"><button id="play" type="button">Pause</button><input id="slider" type="range" min="0" max="0" value="0"
 aria-label="frame"><span id="frame"></span><span id="frame-error"></span>
<label>fps <input id="fps" type="number" min="0.001" step="any"></label></div>
<div id="caption">{caption}</div>
<pre id="errors"></pre>
<script type="application/json" id="famc-data">{_script_json(data)}</script>
<script type="module">{SCRIPT}</script>
</body>
</html>
"""
