"""The package layout rules of issue 18, read from the source (AST, nothing imported):

- ``garment_ops.learn`` never imports ``garment_ops.drape`` (learning is pure of the
  simulator; what simulates a model's output lives in ``workflows/``);
- ``workflows/`` never imports ``garment_ops.cli`` (the command line calls workflows,
  never the other way round);
- no module in ``garment_ops/`` or ``workflows/`` is over ``MAX_LINES`` lines.

Function-local and relative imports count. Each failure names file and line.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 600
"""The issue's limit on one module's length."""


def _modules(*tops: str, root: Path = ROOT) -> list[Path]:
    return sorted(p for top in tops for p in (root / top).rglob("*.py"))


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path, root: Path = ROOT) -> list[tuple[int, str]]:
    """(line, dotted name) of every import in ``path``, anywhere in it (function-local
    too), relative ones resolved against the file's package. ``from a import b`` yields
    both ``a`` and ``a.b`` (b may be a module)."""
    name = _module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*up, base] if base else up)
            out.append((node.lineno, base))
            out += [(node.lineno, f"{base}.{a.name}") for a in node.names if a.name != "*"]
    return out


def _is_under(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def forbidden_imports(files: list[Path], package: str, root: Path = ROOT) -> list[str]:
    """'file:line imports name' for every import of ``package`` (or a module in it) in ``files``."""
    hits = []
    for f in files:
        seen = set()
        for line, mod in imported_modules(f, root):
            if _is_under(mod, package) and line not in seen:
                seen.add(line)
                hits.append(f"{f.relative_to(root)}:{line} imports {mod}")
    return hits


def oversized(files: list[Path], root: Path = ROOT, limit: int = MAX_LINES) -> list[str]:
    out = []
    for f in files:
        n = len(f.read_text(encoding="utf-8").splitlines())
        if n > limit:
            out.append(f"{f.relative_to(root)} has {n} lines (limit {limit})")
    return out


def test_learning_does_not_import_the_simulator():
    hits = forbidden_imports(_modules("garment_ops/learn"), "garment_ops.drape")
    assert not hits, "garment_ops.learn must not import garment_ops.drape:\n" + "\n".join(hits)


def test_workflows_do_not_import_the_command_line():
    hits = forbidden_imports(_modules("workflows"), "garment_ops.cli")
    assert not hits, "workflows/ must not import garment_ops.cli:\n" + "\n".join(hits)


def test_no_module_is_over_the_line_limit():
    big = oversized(_modules("garment_ops", "workflows"))
    assert not big, "split these modules:\n" + "\n".join(big)


# ---------------------------------------------------------------- the rules can fail


@pytest.fixture()
def bad_tree(tmp_path):
    """A tiny copy of the layout with one offender of each rule."""
    learn = tmp_path / "garment_ops" / "learn"
    learn.mkdir(parents=True)
    (tmp_path / "garment_ops" / "__init__.py").write_text("")
    (learn / "__init__.py").write_text("")
    (learn / "ok.py").write_text("import numpy as np\nfrom .model import GarmentModel\nfrom garment_ops.body import make_body\n")
    (learn / "local.py").write_text("def f():\n    from garment_ops.drape import Draper\n    return Draper\n")
    (learn / "rel.py").write_text("from ..drape.settings import DrapeSettings\n")
    (learn / "relpkg.py").write_text("x = 1\nfrom .. import drape\n")
    (learn / "plain.py").write_text("import garment_ops.drape.quality as q\n")
    wf = tmp_path / "workflows"
    wf.mkdir()
    (wf / "a.py").write_text("from garment_ops import cli\n")
    (wf / "b.py").write_text("import argparse\n\n\ndef main():\n    from garment_ops.cli.body import run\n")
    (wf / "c.py").write_text("from garment_ops.inputs import parse_betas\n" + "x = 1\n" * 600)
    return tmp_path


def test_the_import_rules_name_every_offender(bad_tree):
    learn = forbidden_imports(_modules("garment_ops/learn", root=bad_tree), "garment_ops.drape", bad_tree)
    assert learn == [
        "garment_ops/learn/local.py:2 imports garment_ops.drape",
        "garment_ops/learn/plain.py:1 imports garment_ops.drape.quality",
        "garment_ops/learn/rel.py:1 imports garment_ops.drape.settings",
        "garment_ops/learn/relpkg.py:2 imports garment_ops.drape",
    ]
    wf = forbidden_imports(_modules("workflows", root=bad_tree), "garment_ops.cli", bad_tree)
    assert wf == ["workflows/a.py:1 imports garment_ops.cli", "workflows/b.py:5 imports garment_ops.cli.body"]


def test_the_line_limit_names_the_long_module(bad_tree):
    assert oversized(_modules("garment_ops", "workflows", root=bad_tree), bad_tree) == [
        "workflows/c.py has 601 lines (limit 600)"]
