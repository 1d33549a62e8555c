"""``famc-view``: the page's data unpacks to the decoded and original frames, the command line
follows the famc-* conventions, and headless Chromium plays the page.

The browser test serves the page and npm ``three`` (from ``.cache/node``, as
tests/test_gltf_threejs.py) on 127.0.0.1 from an ``http.server`` thread,
screenshots two frames (``#frame=N``) with ``chromium --headless
--screenshot --dump-dom`` and checks that the page drew them (``data-state``,
and a probe of the positions it computed, against Python's unpacking), that
the two pictures differ and show the grey original and the coloured heat map,
and that the console holds nothing but Chromium's own software-compositing
message.  A page pointed at a missing three.js must report the error.  It is
skipped, with the reason, where no Chromium is installed.
"""
from __future__ import annotations

import base64
import functools
import html
import http.server
import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import threading
import zlib
from pathlib import Path

import numpy as np
import pytest

from famc.conformance.view import THREE_URL, build_page
from famc.conformance.view.cli import main
from famc.conformance.view.page import import_base

STREAM = "famc_c08_chain_frame_rate"      # a conformance stream: 12 frames at 25 fps, no encoding needed
FRAMES = 12


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    """A conformance stream, the frames it was encoded from, and those frames as OBJ + PC2."""
    from famc.conformance.generate import spec_by_name
    from famc.conformance.runner import package_streams
    from famc.decoder.formats import write_obj, write_pc2
    s = spec_by_name(STREAM).animation()
    folder = tmp_path_factory.mktemp("view")
    stream = (package_streams() / f"{STREAM}.famc").read_bytes()
    (folder / "s.famc").write_bytes(stream)
    write_obj(folder / "s.obj", s.frames[0].astype(np.float32), s.faces)
    write_pc2(folder / "s.pc2", s.frames.astype(np.float32))
    from famc.encoder.formats import read_animation
    original = read_animation(folder / "s.obj", folder / "s.pc2").frames
    assert original.shape == (FRAMES, 56, 3)
    return {"folder": folder, "stream": stream, "original": original}


def _data(page: str) -> dict:
    return json.loads(re.search(r'<script type="application/json" id="famc-data">(.*?)</script>',
                                page, re.S).group(1))


def _bytes(b64: str) -> np.ndarray:
    return np.frombuffer(zlib.decompress(base64.b64decode(b64)), dtype=np.uint8)


def _u16(b64: str, shape: tuple[int, ...]) -> np.ndarray:
    planes = _bytes(b64).reshape(2, -1).astype(np.uint16)
    return (planes[0] | (planes[1] << 8)).reshape(shape)


def unpack(page: str) -> dict:
    """What the page's script computes, redone in Python from the page alone."""
    d = _data(page)
    F, V = d["frames"], d["vertices"]
    paths = (3, V, F)                                   # trajectories: axis, vertex, frame
    lo, step = np.array(d["lo"]), np.array(d["step"])
    out = {"faces": _bytes(d["faces"]).view("<u4").reshape(-1, 3), "data": d}
    q_orig = None
    if d["original"] is not None:
        q_orig = np.cumsum(_u16(d["original"], paths), axis=2, dtype=np.uint16)
        out["original"] = (lo + q_orig.transpose(2, 1, 0) * step).astype(np.float32)
        out["codes"] = _bytes(d["error"]).reshape(V, F).T
    sent = _u16(d["decoded"], paths)
    q_dec = sent + q_orig if d["decodedMode"] == "original" else np.cumsum(sent, axis=2, dtype=np.uint16)
    out["decoded"] = (lo + q_dec.transpose(2, 1, 0) * step).astype(np.float32)
    return out


def test_page_unpacks_to_the_decoded_and_original_frames(sample):
    from famc.decoder import decode
    from famc.encoder.metrics import compare
    anim = decode(sample["stream"])
    page = build_page(sample["stream"], sample["original"], name="s.famc")
    got = unpack(page)
    half = np.array(got["data"]["step"]) / 2 * (1 + 1e-6)
    assert np.all(np.abs(got["decoded"] - anim.frames) <= half + 1e-7)
    assert np.all(np.abs(got["original"] - sample["original"]) <= half + 1e-7)
    np.testing.assert_array_equal(got["faces"], anim.faces)
    errors = np.linalg.norm(sample["original"] - anim.frames, axis=2)
    peak = errors.max()
    assert peak > 0 and np.isclose(max(got["data"]["frameMaxError"]), peak)
    np.testing.assert_allclose(got["data"]["frameMaxError"], errors.max(axis=1), rtol=1e-12)
    assert np.all(np.abs(got["codes"] - errors * 255 / peak) <= 0.5 + 1e-9)
    m = compare(sample["original"], anim.frames, len(sample["stream"]))
    assert f"KG error {m['kg_error']:.4f} %" in page and f"{len(sample['stream'])} bytes" in page
    assert f"{m['bpvf']:.3f} bpvf" in page and f"RMSE {m['rmse']:.3e}" in page
    # One scale for several pages: larger errors take the top colour.
    scale = float(np.median(errors))
    fixed_page = build_page(sample["stream"], sample["original"], error_max=scale)
    fixed = unpack(fixed_page)
    assert np.all(np.abs(fixed["codes"] - np.minimum(errors, scale) * 255 / scale) <= 0.5 + 1e-9)
    assert (fixed["codes"] == 255).mean() > 0.4 and f"≥ {scale:.2e}</span>" in fixed_page
    # The stream alone: one view, the frames sent along time.
    alone = unpack(build_page(sample["stream"]))
    assert alone["data"]["original"] is None and alone["data"]["error"] is None
    assert np.all(np.abs(alone["decoded"] - anim.frames) <= half + 1e-7)


def test_cli_writes_the_page_and_refuses_a_wrong_original(sample, tmp_path, capsys):
    f = sample["folder"]
    page = tmp_path / "p.html"
    assert main([str(f / "s.famc"), "-o", str(page)]) == 0
    text = page.read_text()
    assert f'"three":"{THREE_URL}/build/three.module.js"' in text and "<b>s.famc</b>" in text
    assert import_base("node_modules/three/") == "./node_modules/three"      # import maps need ./
    assert import_base("../three") == "../three" and import_base("/three") == "/three"
    # A cache of other frames: one line, exit 1, the previous page untouched.
    from famc.decoder.formats import write_pc2
    write_pc2(tmp_path / "short.pc2", sample["original"][:3].astype(np.float32))
    capsys.readouterr()
    assert main([str(f / "s.famc"), "-i", str(f / "s.obj"), "--cache", str(tmp_path / "short.pc2"),
                 "-o", str(page)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("famc-view: error: the original has 3 frames") and err.count("\n") == 1
    assert page.read_text() == text and sorted(os.listdir(tmp_path)) == ["p.html", "short.pc2"]
    assert main([str(f / "s.famc"), "-o", str(f / "s.famc")]) == 1          # never over an input
    with pytest.raises(SystemExit) as usage:
        main([str(f / "s.famc"), "--cache", str(f / "s.pc2"), "-o", str(page)])
    assert usage.value.code == 2
    assert main([str(f / "s.famc"), "-i", str(f / "s.obj"), "--cache", str(f / "s.pc2"), "--error-max", "-1",
                 "-o", str(page)]) == 1
    assert "positive" in capsys.readouterr().err
    with pytest.raises(SystemExit) as scale_alone:
        main([str(f / "s.famc"), "--error-max", "0.1", "-o", str(page)])
    assert scale_alone.value.code == 2
    with pytest.raises(SystemExit) as version:
        main(["--version"])
    import famc.encoder
    assert version.value.code == 0 and capsys.readouterr().out.strip() == f"famc-view {famc.encoder.__version__}"


# ----------------------------------------------------------------------------- headless Chromium

_CHROMIUM = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
          "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync",
          "--enable-logging=stderr", "--v=0", "--window-size=800,450", "--virtual-time-budget=4000")
# With --disable-gpu the compositor reads every WebGL frame back; Chromium logs that as a
# console message of the page (a bare gl.clear() page gets it too): not the viewer's.
_BROWSER_OWN = re.compile(r"GL Driver Message \(OpenGL, Performance, [^)]*\): GPU stall due to ReadPixels")


def _browser() -> str:
    for name in (os.environ.get("FAMC_CHROMIUM"), *_CHROMIUM):
        if name and shutil.which(name):
            return shutil.which(name)
    pytest.skip("no Chromium on the PATH (Debian: apt-get install chromium; .ci/run installs it when root)")


@pytest.fixture(scope="module")
def served(sample, tmp_path_factory):
    """``(folder, url)``: a folder served on 127.0.0.1 holding npm ``three`` as ``three/``."""
    browser = _browser()
    from test_gltf_validator import _PREFIX, _install
    package = _PREFIX / "node_modules" / "three"
    _install(package)
    root = tmp_path_factory.mktemp("site")
    (root / "three").symlink_to(package.resolve(), target_is_directory=True)
    quiet = type("Quiet", (http.server.SimpleHTTPRequestHandler,), {"log_message": lambda *a: None})
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(quiet, directory=str(root)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield browser, root, f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


def _chromium(browser: str, url: str, folder: Path, shot: Path | None) -> subprocess.Popen:
    profile = tempfile.mkdtemp(prefix="profile-", dir=folder)          # a fresh profile per run
    args = [browser, *_FLAGS, f"--user-data-dir={profile}", "--dump-dom"]
    args += [f"--screenshot={shot}"] if shot else []
    return subprocess.Popen(args + [url], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _finish(process: subprocess.Popen) -> tuple[str, str]:
    try:
        out, err = process.communicate(timeout=180)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        pytest.fail("headless Chromium did not finish within 180 s")
    assert process.returncode == 0, err[-2000:]
    return out, err


def _body(dom: str) -> dict:
    attrs = dict(re.findall(r'data-([\w-]+)="([^"]*)"', re.search(r"<body[^>]*>", dom).group(0)))
    attrs["errors"] = html.unescape(re.search(r'<pre id="errors">(.*?)</pre>', dom, re.S).group(1))
    return attrs


def _console(err: str) -> list[str]:
    lines = [line for line in err.splitlines() if ":CONSOLE" in line]
    return [line for line in lines if not _BROWSER_OWN.search(line)]


def _picture(path: Path) -> np.ndarray:
    from matplotlib.image import imread
    return imread(path)[..., :3]


def test_chromium_plays_the_page(sample, served):
    browser, root, base = served
    page = build_page(sample["stream"], sample["original"], name="s.famc", three_url=f"{base}/three")
    (root / "s.html").write_text(page)
    (root / "bad.html").write_text(build_page(sample["stream"], name="bad", three_url=f"{base}/missing"))
    shown = (1, FRAMES - 2)
    runs = [_chromium(browser, f"{base}/s.html#frame={t}", root, root / f"f{t}.png") for t in shown]
    runs.append(_chromium(browser, f"{base}/bad.html", root, None))
    results = [_finish(p) for p in runs]
    got = unpack(page)
    for t, (dom, err) in zip(shown, results):
        body = _body(dom)
        assert body["state"] == "ready" and body["errors"] == "", body
        assert body["frame"] == str(t) and f"frame {t} ({t + 1}/{FRAMES})" in dom
        total, codes = body["probe"].split()
        assert float(total) == pytest.approx(got["decoded"][t].astype(np.float64).sum(), rel=1e-9, abs=1e-9)
        assert int(codes) == int(got["codes"][t].sum()) > 0
        assert _console(err) == []
    a, b = (_picture(root / f"f{t}.png") for t in shown)
    view = slice(30, 330)                              # the canvas, below the labels, above the legend
    assert np.mean(np.abs(a[view] - b[view]).max(axis=2) > 0.1) > 0.005     # the frames differ
    for picture in (a, b):
        left, right = picture[view, :400], picture[view, 400:]
        grey = (left.min(axis=2) > 0.45) & (np.ptp(left, axis=2) < 0.05)           # the lit original
        vivid = np.ptp(right, axis=2) > 0.4                                         # the heat map
        assert grey.mean() > 0.01 and vivid.mean() > 0.01
        assert np.mean(np.ptp(left, axis=2) > 0.4) < 0.001                          # and none on the left
    bad_dom, bad_err = results[2]
    bad = _body(bad_dom)
    assert bad["state"] == "error" and "cannot load" in bad["errors"] and "/missing/" in bad["errors"]
