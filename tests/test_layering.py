"""The house's layering and size rules, checked on the source (docs/architecture.md).

* ``pipeline/`` (the framework) imports nothing from ``stages/`` or ``reports/``;
* no import sits inside a function unless a comment on that line or the line before says why;
* no function in ``pipeline/``, ``robots/`` or ``stages/`` is over 80 lines, except those listed with their reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("pipeline", "robots", "stages", "reports")
MAX_FUNCTION_LINES = 80
LONG_FUNCTIONS: dict[str, str] = {}
"""``path:function`` -> why it may be longer than MAX_FUNCTION_LINES (none today)."""


def _modules(*packages: str) -> list[Path]:
    return sorted(p for pkg in packages for p in (ROOT / pkg).rglob("*.py"))


def _imported(tree: ast.AST) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.append((node.lineno, node.module))
    return out


def test_the_framework_imports_no_stage_and_no_report() -> None:
    bad = [f"{p.relative_to(ROOT)}:{line} imports {name}" for p in _modules("pipeline")
           for line, name in _imported(ast.parse(p.read_text()))
           if name.startswith(("swingopt.stages", "swingopt.reports"))]
    assert not bad, "\n".join(bad)
    assert len(_modules("pipeline")) >= 10  # the walk found the framework


def test_the_walk_would_see_a_framework_import_of_a_stage() -> None:
    tree = ast.parse("def f():\n    from swingopt.stages.offline import stage\n")
    assert (2, "swingopt.stages.offline") in _imported(tree)


def _inline_imports(path: Path) -> list[str]:
    src = path.read_text().splitlines()
    out = []
    for fn in ast.walk(ast.parse("\n".join(src))):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    line, prev = src[node.lineno - 1], src[node.lineno - 2] if node.lineno > 1 else ""
                    if "#" not in line and not prev.strip().startswith("#"):
                        out.append(f"{path.relative_to(ROOT)}:{node.lineno}: {line.strip()}")
    return out


def test_no_import_inside_a_function_without_a_comment_saying_why() -> None:
    bad = [b for p in _modules(*PACKAGES) for b in _inline_imports(p)]
    assert not bad, "\n".join(bad)


def _long_functions(path: Path) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            n = node.end_lineno - node.lineno + 1  # type: ignore[operator]
            key = f"{path.relative_to(ROOT)}:{node.name}"
            if n > MAX_FUNCTION_LINES and key not in LONG_FUNCTIONS:
                out.append(f"{key} ({n} lines)")
    return out


@pytest.mark.parametrize("package", ["pipeline", "robots", "stages"])
def test_no_function_is_over_80_lines(package: str) -> None:
    bad = [b for p in _modules(package) for b in _long_functions(p)]
    assert not bad, "\n".join(bad)
