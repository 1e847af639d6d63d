"""``evaluate -o DIR``: the report folder is evaluate's own. A folder holding other files is
refused unless --force, and even with --force no file evaluate did not write is replaced or
deleted; an -o that is one of the inputs is refused."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner, Result

from streamplace.cli import main

#: each test runs evaluate on a lab
pytestmark = pytest.mark.slow

#: The smallest evaluation the command line can ask for.
SMALL = [
    "--epochs",
    "3,2",
    "--layers",
    "32,16",
    "--normalizations",
    "local",
    "--baselines",
    "none",
    "--no-fine-tune",
    "--no-progress",
]


def _evaluate(logs: list[Path], out: Path, *extra: str) -> Result:
    args = ["evaluate", *map(str, logs), "-o", str(out), *SMALL, *extra]
    return CliRunner().invoke(main, args)


def _one_line(result: Result) -> str:
    err = result.stderr
    assert err.count("\n") == 1 and err.startswith("streamplace: "), err
    return err


def test_a_folder_holding_other_files_is_refused_without_force(lab_logs, tmp_path) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_bytes(b"my notes\n")
    result = _evaluate(lab_logs, out, "--no-plots")
    assert result.exit_code == 2
    assert "holds files evaluate did not write (notes.txt)" in _one_line(result)
    assert "--force" in result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert (out / "notes.txt").read_bytes() == b"my notes\n"


def test_force_never_deletes_a_users_figure(lab_logs, tmp_path) -> None:
    out = tmp_path / "mine"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "mine.png").write_bytes(b"\x89PNG my own figure")
    refused = _evaluate(lab_logs, out)
    assert refused.exit_code == 2
    assert "holds files evaluate did not write (figures)" in _one_line(refused)
    assert (out / "figures" / "mine.png").read_bytes() == b"\x89PNG my own figure"
    result = _evaluate(lab_logs, out, "--force")
    assert result.exit_code == 0, result.stderr
    assert (out / "figures" / "mine.png").read_bytes() == b"\x89PNG my own figure"
    assert (out / "figures" / "accuracy-vs-acceptance.png").is_file()
    assert (out / "report.md").is_file()
    # the folder is evaluate's now: a second call needs no --force, and still keeps it
    again = _evaluate(lab_logs, out)
    assert again.exit_code == 0, again.stderr
    assert (out / "figures" / "mine.png").read_bytes() == b"\x89PNG my own figure"


def test_force_never_replaces_a_users_report_file(lab_logs, tmp_path) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "report.md").write_bytes(b"# my report\n")
    refused = _evaluate(lab_logs, out, "--no-plots")
    assert refused.exit_code == 2
    assert "holds files evaluate did not write (report.md)" in _one_line(refused)
    assert (out / "report.md").read_bytes() == b"# my report\n"
    result = _evaluate(lab_logs, out, "--force", "--no-plots")
    assert result.exit_code == 2
    assert f"{out / 'report.md'}: not written by evaluate" in _one_line(result)
    assert (out / "report.md").read_bytes() == b"# my report\n"
    assert not (out / "cache").exists()  # refused before any work


def test_a_report_file_changed_since_is_not_replaced(lab_logs, tmp_path) -> None:
    out = tmp_path / "report"
    assert _evaluate(lab_logs, out, "--no-plots").exit_code == 0
    (out / "results.csv").write_bytes(b"my edits\n")
    result = _evaluate(lab_logs, out, "--no-plots")
    assert result.exit_code == 2
    assert f"{out / 'results.csv'}: not written by evaluate (or changed since)" in _one_line(result)
    assert (out / "results.csv").read_bytes() == b"my edits\n"


def test_an_output_that_is_a_log_is_refused(lab_logs, tmp_path) -> None:
    logs = [shutil.copy(p, tmp_path / p.name) for p in lab_logs]
    before = Path(logs[0]).read_bytes()
    result = _evaluate(logs, Path(logs[0]), "--no-plots")
    assert result.exit_code == 2
    assert f"{logs[0]}: the report folder is also an input ({logs[0]})" in _one_line(result)
    assert Path(logs[0]).read_bytes() == before


@pytest.mark.parametrize("through", ["folder", "symlink"])
def test_an_output_that_is_the_logs_folder_is_refused(through, lab_logs, tmp_path) -> None:
    folder = tmp_path / "logs"
    folder.mkdir()
    for p in lab_logs:
        shutil.copy(p, folder / p.name)
    out = folder
    if through == "symlink":
        out = tmp_path / "report"
        out.symlink_to(folder, target_is_directory=True)
    result = _evaluate([folder], out, "--no-plots")
    assert result.exit_code == 2
    assert f"{out}: the report folder is also an input ({folder})" in _one_line(result)
    assert sorted(p.name for p in folder.iterdir()) == sorted(p.name for p in lab_logs)
