"""How commands talk to a person (streamplace.console): an OS error that escapes is one line;
names that are not UTF-8 are shown with escapes; Ctrl-C while the imports run exits 130
quietly.
"""

from __future__ import annotations

import errno
import os
import textwrap
from pathlib import Path

import pytest
from builders import (
    noisy_renderer,
    synthetic_rows,
    write_sequence,
)
from processes import HANG, child

from streamplace.cli import PackRequest, run_pack, run_render
from streamplace.console import guarded, printable
from streamplace.twin import RenderRequest


def one_line(err: str, *fragments: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("streamplace: ") and "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def test_a_warning_names_the_flag_of_its_field_once(capsys) -> None:
    import warnings

    import click

    from streamplace.errors import StreamplaceWarning

    command = click.Command("x", params=[click.Option(["--jobs", "-j"], type=int)])

    def body() -> int:
        for _ in range(2):  # said once
            note = StreamplaceWarning("{jobs} 2 has nothing to share out", "jobs")
            warnings.warn(note, stacklevel=1)
        return 0

    assert guarded(body, command) == 0
    assert (
        one_line(capsys.readouterr().err) == "streamplace: note: --jobs 2 has nothing to share out"
    )
    # outside a command line, the field's own name
    assert str(StreamplaceWarning("{jobs} 2 has nothing to share out", "jobs")) == (
        "jobs 2 has nothing to share out"
    )


def test_an_os_error_that_escapes_is_one_line(capsys) -> None:
    def body() -> int:
        raise PermissionError(errno.EACCES, "Permission denied", "/some/where")

    assert guarded(body) == 1
    one_line(capsys.readouterr().err, "/some/where", "Permission denied")


def test_pack_with_a_lab_name_that_is_not_utf8(tmp_path: Path, capsys) -> None:
    """Defect: a lab folder name that is not valid UTF-8 gave a traceback in pack."""
    lab = os.fsdecode(b"lab\xe9")
    seq = write_sequence(tmp_path / lab / "seq1_cloudy1", synthetic_rows(4))
    assert run_pack(PackRequest((seq,), tmp_path / "o.mcap", progress=False)) == 1
    line = one_line(capsys.readouterr().err, "not valid UTF-8", "lab\\xe9")
    assert "\udce9" not in line


def test_render_with_a_lab_name_that_is_not_utf8(tmp_path: Path, capsys) -> None:
    """Defect: the same in render."""
    lab = os.fsdecode(b"lab\xe9")
    seq = write_sequence(tmp_path / lab / "seq1_cloudy1", synthetic_rows(4), images=False)
    places = seq / "localization" / "places.lst"
    code = run_render(
        RenderRequest(tmp_path / "out", places=places, condition="cloudy"), renderer=noisy_renderer
    )
    assert code == 1
    one_line(capsys.readouterr().err, "not valid UTF-8", "lab\\xe9")


def test_paths_not_utf8_are_shown_with_escapes(tmp_path: Path, capsys) -> None:
    missing = Path(os.fsdecode(bytes(tmp_path) + b"/caf\xe9/seq1_cloudy1"))
    assert run_pack(PackRequest((missing,), tmp_path / "o.mcap", progress=False)) == 1
    one_line(capsys.readouterr().err, "caf\\xe9", "no such sequence folder")
    assert printable("a\udcffb\nc") == "a\\xffb c"


#: A child whose import of MODULE is interrupted, as Ctrl-C in the first second would.
INTERRUPTED_IMPORT = textwrap.dedent(
    """
    import sys
    class Interrupt:
        def find_spec(self, name, path=None, target=None):
            if name == {module!r}:
                raise KeyboardInterrupt
            return None
    sys.meta_path.insert(0, Interrupt())
    from streamplace.cli import main
    main(sys.argv[1:])
    """
)


@pytest.mark.parametrize(
    ("module", "args"),
    [("cv2", ["info", "x.mcap"]), ("torch", ["train", "x.mcap", "-o", "m.safetensors"])],
)
@pytest.mark.slow
def test_ctrl_c_during_imports_exits_130_quietly(
    tmp_path: Path, module: str, args: list[str]
) -> None:
    """Defect: Ctrl-C during the first second, while imports run, gave a traceback."""
    proc = child(INTERRUPTED_IMPORT.format(module=module), *args)
    _, err = proc.communicate(timeout=HANG)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "Aborted" not in err
    assert err.strip() == ""
