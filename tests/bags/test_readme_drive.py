"""The user guide's twin drive as a robot's recording (docs/recordings.md), run as
written: render two drives, export them as a ROS 1 bag and a rosbag2 folder, train on the
one and replay the other to Rerun, read directly; then pack the second and replay its log,
whose timeline is the recording's."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest
from click.testing import CliRunner
from rrdread import read

from streamplace.cli import main

#: The user guide's page of a robot's own recordings, which holds the block.
PAGE = Path(__file__).resolve().parents[2] / "docs" / "recordings.md"
#: The sentence that introduces the block.
INTRO = "A twin drive as a robot's recording"


def block() -> list[list[str]]:
    """The commands of the first example block after :data:`INTRO`, as arguments."""
    text = PAGE.read_text(encoding="utf-8")
    after = text[text.index(INTRO) :]
    start = after.index("```\n") + 4
    body = after[start : after.index("```", start)]
    commands = []
    for line in body.splitlines():
        words = shlex.split(line.split("  #")[0])
        assert words[0] == "streamplace", line
        commands.append(words[1:])
    return commands


@pytest.mark.slow
def test_the_readme_drive_runs_as_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    commands = block()
    assert [c[0] for c in commands] == [
        "render",
        "render",
        "export",
        "export",
        "info",
        "train",
        "replay",
        "pack",
        "replay",
    ]
    for args in commands:
        result = CliRunner().invoke(main, args)
        assert result.exit_code == 0, (args, result.output)
    from_bag, from_log = read(Path("drive2.rrd")), read(Path("drive2-log.rrd"))
    assert len(from_bag.rows["/camera/image"]) > 100
    for entity, rows in from_log.rows.items():
        assert from_bag.rows[entity] == rows, entity
