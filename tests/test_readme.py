"""The examples of the README and of the user guide under docs/: the commands of one example
block, run in order in one folder, do not write one output file twice (the second would be
refused as an existing output)."""

from __future__ import annotations

import re
import shlex
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
#: The README and every page of the user guide.
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]

#: An output *file* (folders such as render's ``-o twin/`` are written into many times).
FILE = re.compile(r".+\.(mcap|safetensors|rrd|png|json)$")


def blocks() -> list[list[str]]:
    out: list[list[str]] = []
    for page in PAGES:
        inside = False
        for line in page.read_text(encoding="utf-8").splitlines():
            if line.startswith("```"):
                inside = not inside
                if inside:
                    out.append([])
                continue
            if inside and line.startswith("streamplace "):
                out[-1].append(line.split("  #")[0])
    return [b for b in out if b]


def outputs(line: str) -> list[str]:
    """The output files of every command on ``line`` (``a && b`` is two)."""
    found = []
    for command in line.replace("&&", ";").split(";"):
        words = shlex.split(command)
        found += [
            words[k + 1]
            for k, w in enumerate(words[:-1])
            if w in ("-o", "--output", "--rrd") and FILE.match(words[k + 1])
        ]
    return found


def test_no_example_block_writes_one_output_file_twice() -> None:
    found = blocks()
    assert len(found) > 5  # the example blocks were found
    for block in found:
        written = Counter(o for command in block for o in outputs(command))
        assert [o for o, n in written.items() if n > 1] == [], block
