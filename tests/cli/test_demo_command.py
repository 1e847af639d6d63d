"""The demo command's options: a work folder that is a file is an option error."""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from streamplace.cli import main


def test_demo_workdir_that_is_a_file(tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    result = CliRunner().invoke(main, ["demo", "--workdir", str(afile)])
    assert result.exit_code == 2
    assert f"{afile}: not a folder" in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
