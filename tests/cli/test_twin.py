"""The render command's options: out-of-range numbers are option errors."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from streamplace.cli import main


@pytest.mark.parametrize(
    "option",
    [
        ["--run-seed", str(10**30)],
        ["--sequence", str(10**30)],
        ["--run", str(10**30)],
        ["--procedural", str(10**30)],
        ["--first-frame", "-5"],
        ["--stop-frame", "-1"],
        ["--every", "0"],
    ],
)
def test_render_numbers_out_of_range_are_option_errors(tmp_path: Path, option: list[str]) -> None:
    """Defects: huge integers for --run-seed, --sequence or --run gave a traceback; render
    accepted negative frame indices and counted from the end."""
    args = ["render", "--condition", "cloudy", "-o", str(tmp_path / "out"), *option]
    if "--procedural" not in option:
        args += ["--procedural", "3"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2, result.output
    assert "Invalid value" in result.output
    assert not (tmp_path / "out").exists()
