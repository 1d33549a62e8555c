"""The package boundaries of BRIEF §6, checked on the source's AST.

* ``famc.encoder`` never imports ``famc.decoder``, nor the reverse;
* ``famc.encoder`` and ``famc.decoder`` never import ``famc.conformance`` (which imports
  them: a cycle), not even inside a function;
* ``famc.bitstream`` (normative) imports none of encoder, decoder, conformance;
* only ``bitstream/bitio.py`` imports ``bitstring``;
* nothing imports the bare folder names (``import bitstream``): always ``famc.xxx``.

Relative imports are resolved, ``from famc import decoder`` counts as
importing ``famc.decoder``, and ``importlib.import_module("...")`` /
``__import__("...")`` with a literal name are checked too.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("encoder", "decoder", "bitstream", "conformance")   # folders walked (folder -> famc.folder)
FOLDERS = ("encoder", "decoder", "bitstream", "conformance")
FORBIDDEN = {
    "encoder": ("famc.decoder", "famc.conformance"),
    "decoder": ("famc.encoder", "famc.conformance"),
    "conformance": (),
    "bitstream": ("famc.encoder", "famc.decoder", "famc.conformance"),
}
BITSTRING_ALLOWED = "bitstream/bitio.py"


def module_name(rel: Path) -> str:
    """``encoder/formats/obj.py`` -> ``famc.encoder.formats.obj`` (``__init__`` -> the package)."""
    parts = list(rel.with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(["famc", *parts])


def imported_names(tree: ast.AST, module: str, is_package: bool) -> list[tuple[int, str]]:
    """Every (line, absolute module name) a module imports."""
    package = module if is_package else module.rpartition(".")[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.append((node.lineno, target))
            found += [(node.lineno, f"{target}.{alias.name}") for alias in node.names
                      if alias.name != "*"]
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in ("import_module", "__import__"):
                found.append((node.lineno, node.args[0].value))
    return found


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def violations(root: Path) -> list[str]:
    """``file:line: reason`` for every import that breaks a rule, over the walked folders."""
    problems: list[str] = []
    for folder in PACKAGES:
        for path in sorted((root / folder).rglob("*.py")):
            rel = path.relative_to(root)
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(rel))
            names = imported_names(tree, module_name(rel), path.name == "__init__.py")
            for line, name in names:
                where = f"{rel.as_posix()}:{line}"
                for banned in FORBIDDEN[folder]:
                    if _within(name, banned):
                        problems.append(f"{where}: imports {name} (famc.{folder} must not "
                                        f"import {banned})")
                if _within(name, "bitstring") and rel.as_posix() != BITSTRING_ALLOWED:
                    problems.append(f"{where}: imports bitstring (only {BITSTRING_ALLOWED} may)")
                top = name.split(".")[0]
                if top in FOLDERS:
                    problems.append(f"{where}: imports {name}; use famc.{name} (the folders "
                                    "install under the famc namespace)")
    return sorted(set(problems))


def test_package_boundaries_hold():
    problems = violations(ROOT)
    assert not problems, "architecture rules broken:\n" + "\n".join(problems)


def test_walk_sees_the_real_packages():
    # Guards against a vacuous pass (wrong root, renamed folders).
    walked = {p.relative_to(ROOT).as_posix() for f in PACKAGES for p in (ROOT / f).rglob("*.py")}
    assert {"encoder/formats/obj.py", "decoder/formats/obj.py", "bitstream/fileio.py"} <= walked


@pytest.fixture
def bad_tree(tmp_path):
    files = {
        "encoder/__init__.py": "",
        "encoder/a.py": "import os\nfrom famc.decoder.formats import write_pc2\n",
        "encoder/sub/__init__.py": "from ... import decoder\n",
        "encoder/sub/b.py": "from ...decoder import cli\nimport importlib\n"
                            "m = importlib.import_module('famc.decoder.cli')\n",
        "decoder/__init__.py": "",
        "decoder/c.py": "\n\nimport famc.encoder.errors as e\nimport bitstring\n",
        "bitstream/__init__.py": "from famc.bitstream.errors import FamcError\n",
        "bitstream/bitio.py": "import bitstring\n",
        "bitstream/d.py": "def f():\n    from famc.conformance import metrics\n"
                          "from bitstream import errors\n",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    return tmp_path


def test_checker_catches_every_kind_of_violation(bad_tree):
    found = violations(bad_tree)
    expected = [
        "bitstream/d.py:2: imports famc.conformance",
        "bitstream/d.py:3: imports bitstream.errors; use famc.bitstream.errors",
        "decoder/c.py:3: imports famc.encoder.errors (famc.decoder must not import famc.encoder)",
        "decoder/c.py:4: imports bitstring (only bitstream/bitio.py may)",
        "encoder/a.py:2: imports famc.decoder.formats",
        "encoder/sub/__init__.py:1: imports famc.decoder (",
        "encoder/sub/b.py:1: imports famc.decoder",
        "encoder/sub/b.py:3: imports famc.decoder.cli",
    ]
    for message in expected:
        assert any(p.startswith(message) for p in found), (message, found)
    assert not any(p.startswith(("bitstream/bitio.py", "bitstream/__init__.py", "encoder/a.py:1"))
                   for p in found), found


def test_module_names_and_relative_resolution():
    assert module_name(Path("encoder/formats/obj.py")) == "famc.encoder.formats.obj"
    assert module_name(Path("encoder/formats/__init__.py")) == "famc.encoder.formats"
    tree = ast.parse("from . import obj\nfrom .. import errors\nfrom .pc2 import read_pc2\n")
    names = {n for _, n in imported_names(tree, "famc.encoder.formats", is_package=True)}
    assert {"famc.encoder.formats.obj", "famc.encoder.errors", "famc.encoder.formats.pc2"} <= names
    names = {n for _, n in imported_names(tree, "famc.encoder.formats.sequence", is_package=False)}
    assert {"famc.encoder.formats.obj", "famc.encoder.errors"} <= names


# ---- famc.bitstream holds only what the decoder executes (BRIEF §6) -------------------------------

#: Top-level definitions of bitstream/ that neither bitstream/ nor decoder/ names, and why they
#: stay: the readers and the writer of the one definition of every structure, whole streams or a
#: payload on its own (the tools', tests' and encoder's entry points of the same syntax), and the
#: ae(v) descriptors of the header structures' SyntaxEngine.ae (no structure codes a header
#: element with ae(v) today).
NOT_DECODER_PATH = {"build_stream", "parse_stream", "read_payload", "read_structure",
                    "FL", "Flag", "TU", "EGk", "UEGk"}


def _names_used(paths) -> set[str]:
    used: set[str] = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Name):
                used.add(node.id)
            elif isinstance(node, ast.Attribute):
                used.add(node.attr)
    return used


def unused_by_decoder(root: Path = ROOT) -> dict[str, str]:
    """Top-level functions and classes of bitstream/ whose name no module of bitstream/ or
    decoder/ uses (a name, an attribute), by name -> the file defining them.

    By name, not by a call graph: a helper named only by another unused helper slips through,
    but a new encoder- or test-only helper put into bitstream/ is caught."""
    normative = sorted((root / "bitstream").rglob("*.py"))
    used = _names_used(normative + sorted((root / "decoder").rglob("*.py")))
    out: dict[str, str] = {}
    for path in normative:
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and node.name not in used:
                out[node.name] = path.relative_to(root).as_posix()
    return out


def test_bitstream_holds_only_what_the_decoder_runs():
    extra = {n: f for n, f in unused_by_decoder().items() if n not in NOT_DECODER_PATH}
    assert not extra, (f"defined in bitstream/ but named nowhere in bitstream/ or decoder/ (move it to "
                       f"encoder/, or conformance/ for tools and tests): {extra}")
    assert NOT_DECODER_PATH <= set(unused_by_decoder()), "a listed exception is used now: drop it"


def test_the_decoder_path_check_sees_a_stray_helper(tmp_path):
    for folder in ("bitstream", "decoder"):
        (tmp_path / folder).mkdir()
    (tmp_path / "bitstream" / "a.py").write_text("def used():\n    pass\n\n\ndef stray():\n    used()\n")
    (tmp_path / "decoder" / "b.py").write_text("from famc.bitstream.a import used\nused()\n")
    assert unused_by_decoder(tmp_path) == {"stray": "bitstream/a.py"}
