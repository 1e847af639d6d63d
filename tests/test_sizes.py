"""Every module, function and signature of the package stays small enough to read whole:
a module at most 450 lines, a function at most 80, and at most 8 parameters besides
``self`` (a bundle of settings is a frozen dataclass, whose generated constructor is not
written here; a click command takes ``**options`` into its typed request). Read with
:mod:`ast`, so nothing is imported."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import streamplace

PACKAGE = Path(streamplace.__file__).parent
MODULES = sorted(PACKAGE.rglob("*.py"))
MODULE_LINES = 450
FUNCTION_LINES = 80
PARAMETERS = 8


def oversized(source: str) -> list[str]:
    """Each function of ``source`` over the limits, as ``name: what``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        lines = (node.end_lineno or node.lineno) - node.lineno + 1
        a = node.args
        named = [*a.posonlyargs, *a.args, *a.kwonlyargs]
        if named and named[0].arg in ("self", "cls"):
            named = named[1:]
        count = len(named) + (a.vararg is not None) + (a.kwarg is not None)
        if lines > FUNCTION_LINES:
            found.append(f"{node.name}: {lines} lines")
        if count > PARAMETERS:
            found.append(f"{node.name}: {count} parameters")
    return found


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_a_module_and_its_functions_are_small(path: Path) -> None:
    source = path.read_text(encoding="utf-8")
    assert len(source.splitlines()) <= MODULE_LINES
    assert oversized(source) == []


def test_the_size_check_can_fail() -> None:
    long_body = "\n".join(f"    x{i} = {i}" for i in range(FUNCTION_LINES))
    source = (
        f"def long():\n{long_body}\n"
        "def wide(a, b, c, d, e, f, g, h, i): pass\n"
        "class C:\n    def fits(self, a, b, c, d, e, f, g, h): pass\n"
        "def starred(a, b, c, d, e, f, g, *args, **kwargs): pass\n"
    )
    assert oversized(source) == [
        "long: 81 lines",
        "wide: 9 parameters",
        "starred: 9 parameters",
    ]
