"""An output in a folder that takes no new files (``/proc``): a regular file by its mode,
which no command can replace, since an output is written beside its target and renamed
into place.

``train -o /proc/version --force`` said "cannot write here: No such file or directory"
about a file that exists (creating the temporary beside it fails with ENOENT). Now one
line says what is wrong: a file this command cannot replace, in a folder that takes no new
files. Through the command line (train, pack) and the library (check_output)."""

from __future__ import annotations

from pathlib import Path

import pytest
from builders import synthetic_rows, write_sequence
from click.testing import CliRunner

from streamplace.atomic import check_output, release
from streamplace.classifier.modelfile import load_model
from streamplace.cli import main
from streamplace.errors import UsageError
from streamplace.logs.pack import pack

PROC = Path("/proc/version")
TINY = ["--layers", "8", "--epochs", "1", "--fine-tune-epochs", "1", "--quiet"]

needs_proc = pytest.mark.skipif(
    not PROC.is_file() or not Path("/proc").is_dir(), reason="no /proc/version here"
)


@pytest.fixture(scope="module")
def sequence(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("seq")
    return write_sequence(root / "freiburg" / "seq1_cloudy1", synthetic_rows(12))


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory, sequence: Path) -> Path:
    out = tmp_path_factory.mktemp("log") / "run.mcap"
    pack([sequence], out, progress=False)
    return out


FOLDER = "its folder /proc takes no new files (a virtual file system such as /proc or /sys)"


def refusal(err: str, path: Path, exists: bool) -> None:
    reason = (
        f"a file this command cannot replace, since {FOLDER} and an output is written "
        "beside its target, then renamed into place"
        if exists
        else FOLDER
    )
    assert err.splitlines() == [
        f"streamplace: {path}: cannot write here: {reason}; give a path in an ordinary folder"
    ]
    assert "No such file or directory" not in err


@needs_proc
@pytest.mark.parametrize("command", ["train", "pack"])
def test_an_output_in_proc_is_a_file_the_command_cannot_replace(
    command: str, log: Path, sequence: Path
) -> None:
    before = PROC.read_bytes()
    source = [str(log), *TINY] if command == "train" else [str(sequence)]
    result = CliRunner().invoke(main, [command, *source, "-o", str(PROC), "--force"])
    assert result.exit_code == 2
    assert result.stdout == ""
    refusal(result.stderr, PROC, exists=True)
    assert PROC.read_bytes() == before


@needs_proc
def test_a_new_output_in_proc_cannot_be_created(log: Path) -> None:
    new = Path("/proc/streamplace-no-such-entry.safetensors")
    result = CliRunner().invoke(main, ["train", str(log), *TINY, "-o", str(new)])
    assert result.exit_code == 2
    refusal(result.stderr, new, exists=False)
    assert not new.exists()


@needs_proc
def test_check_output_says_so_in_the_library_too(tmp_path: Path) -> None:
    replace = r"^/proc/version: cannot write here: a file this command cannot replace, since"
    with pytest.raises(UsageError, match=replace):
        check_output(PROC, force=True)
    # control: a regular file in an ordinary folder passes, with --force
    ordinary = tmp_path / "m.safetensors"
    ordinary.write_bytes(b"old")
    check_output(ordinary, force=True)
    release(ordinary)


@pytest.mark.slow
def test_control_train_and_pack_write_an_ordinary_output(
    tmp_path: Path, log: Path, sequence: Path
) -> None:
    model = tmp_path / "m.safetensors"
    model.write_bytes(b"an earlier model")
    result = CliRunner().invoke(main, ["train", str(log), *TINY, "-o", str(model), "--force"])
    assert result.exit_code == 0, result.stderr
    assert load_model(model).head == "fine-tuned"
    packed = tmp_path / "run.mcap"
    result = CliRunner().invoke(main, ["pack", str(sequence), "-o", str(packed)])
    assert result.exit_code == 0, result.stderr
    assert packed.stat().st_size > 0
