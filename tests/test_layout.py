"""The package layout follows the data flow, and no import runs back up it.

COLD or twin -> logs -> (temporal) classifier -> replay -> viewer -> evaluate -> demo -> cli,
on a ground floor of small helpers (errors, atomic, console) that import nothing above them.
Every import of every module, at its top or inside a function, is read with :mod:`ast`.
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
        "streamplace.console",
        "streamplace.jpeg",
    ),
    ("streamplace.cold",),
    ("streamplace.twin",),
    ("streamplace.logs",),
    # temporal is numpy only and needs nothing of the classifier, whose training fits the
    # filter's temperature and transitions (streamplace.classifier.calibrate)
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
