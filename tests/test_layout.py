"""The package layout follows the data flow, and no import runs back up it.

COLD or twin -> logs -> bags -> (temporal) classifier -> replay -> viewer -> evaluate -> demo
-> cli,
on a ground floor of small helpers (errors, atomic, console, cluster) that import nothing
above them.
Within a stage, no modules import each other in a circle. Every import of every module, at
its top or inside a function, is read with :mod:`ast`.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import streamplace

PACKAGE = Path(streamplace.__file__).parent

#: Each stage of the flow, lowest first; a module may import its own stage and those below.
LAYERS: tuple[tuple[str, ...], ...] = (
    (
        "streamplace",
        "streamplace.errors",
        "streamplace.atomic",
        "streamplace.liveness",
        "streamplace.outdir",
        "streamplace.console",
        "streamplace.jpeg",
        "streamplace.cluster",  # a Dask cluster's client; distributed imported lazily
    ),
    ("streamplace.cold",),
    ("streamplace.twin",),
    ("streamplace.logs",),
    # a robot's own recordings, read into frames and packed as logs
    ("streamplace.bags",),
    # temporal is numpy (and scipy's k-d tree) only and needs nothing of the classifier,
    # whose training fits the filter's temperature and transitions
    # (streamplace.classifier.calibrate)
    ("streamplace.temporal",),
    ("streamplace.classifier",),
    ("streamplace.replay",),
    ("streamplace.viewer",),
    ("streamplace.evaluate",),
    ("streamplace.demo",),
    ("streamplace.cli",),
)


def layer_of(module: str) -> int:
    best = -1
    best_len = -1
    for rank, names in enumerate(LAYERS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and len(name) > best_len:
                # "streamplace" itself only matches exactly: it is the ground floor's package
                if name == "streamplace" and module != name:
                    continue
                best, best_len = rank, len(name)
    if best < 0:
        raise AssertionError(f"{module}: not in any layer of the data flow; add it to LAYERS")
    return best


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("streamplace"))
        elif (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.level == 0
            and node.module.startswith("streamplace")
        ):
            found.add(node.module)
    return found


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_belongs_to_a_layer() -> None:
    for path in MODULES:
        layer_of(module_name(path))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_no_import_runs_back_up_the_flow(path: Path) -> None:
    here = module_name(path)
    rank = layer_of(here)
    upward = sorted(m for m in imports_of(path) if layer_of(m) > rank)
    assert not upward, f"{here} (layer {rank}) imports from later in the flow: {upward}"


def test_the_check_can_fail() -> None:
    """The rule really ranks the stages: a replay module importing the CLI is flagged."""
    assert layer_of("streamplace.cli.logs") > layer_of("streamplace.replay.pipeline")
    assert layer_of("streamplace.logs.reader") < layer_of("streamplace.classifier.model")
    assert layer_of("streamplace.errors") == 0
    with pytest.raises(AssertionError, match="not in any layer"):
        layer_of("streamplace.elsewhere")


def imported_modules(path: Path, known: set[str]) -> set[str]:
    """The package's modules that ``path`` imports: ``from a.b import c`` names module
    ``a.b.c`` when there is one, else ``a.b`` (the package's ``__init__``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name in known)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module in known:
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                found.add(sub if sub in known else node.module)
    return found


def circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan 1972), each
    sorted: the sets of modules that import each other in a circle."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(edges.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            visit(node)
    return sorted(found)


STAGES = [names[0] for names in LAYERS]


@pytest.mark.parametrize("stage", range(len(LAYERS)), ids=lambda i: STAGES[i])
def test_no_import_circle_within_a_stage(stage: int) -> None:
    known = {module_name(path) for path in MODULES}
    edges = {
        module_name(path): {m for m in imported_modules(path, known) if layer_of(m) == stage}
        - {module_name(path)}
        for path in MODULES
        if layer_of(module_name(path)) == stage
    }
    assert not circles(edges), f"modules of {STAGES[stage]} import each other: {circles(edges)}"


def test_the_circle_check_can_fail() -> None:
    """A circle of three is found, a chain is not, and a submodule named in ``from a import
    b`` counts as an import of ``a.b``."""
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    here = PACKAGE / "twin" / "render" / "camera.py"
    known = {module_name(path) for path in MODULES}
    assert "streamplace.twin.scene.textures" in imported_modules(here, known)
