"""An empty path given to ``pack``, ``info``, ``train`` or ``filters``: ``Path("")`` is
``.``, so ``train ""`` (an unset shell variable) trained on every log in the current
folder, and ``pack ""`` named the folder ``.``. Each is an option error that says the path
is empty, before any work."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from streamplace.cli import main


@pytest.mark.parametrize(
    ("args", "param"),
    [
        (["pack", "", "-o", "out.mcap"], "'SEQ_DIRS...'"),
        (["pack", "seq1_cloudy1", "-o", ""], "'-o' / '--output'"),
        (["info", ""], "'LOG'"),
        (["train", "", "-o", "model.safetensors"], "'LOGS...'"),
        (["train", "a.mcap", "-o", ""], "'-o' / '--output'"),
        (["filters", "", "-o", "f.png"], "'MODEL'"),
        (["filters", "model.safetensors", "-o", ""], "'-o' / '--output'"),
    ],
)
def test_an_empty_path_is_an_option_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, args: list[str], param: str
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a.mcap").write_bytes(b"a log of the current folder\n")
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2, result.output
    assert (
        f"Error: Invalid value for {param}: an empty path ('') names no file or folder"
        in result.stderr
    )
    assert "Traceback" not in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mcap"]
