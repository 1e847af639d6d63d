"""``render --force`` replaces a sequence folder a render made (it holds ``twin.json``),
never a user's folder of the same name (a real COLD sequence, say) nor a link: each is
refused in one line before any frame is rendered, and the user's files keep their bytes."""

from __future__ import annotations

from pathlib import Path

import pytest

from streamplace.cli import run_render
from streamplace.twin.request import RenderRequest


def refuse(*args: object) -> object:
    raise AssertionError("the render started despite a refused output")


@pytest.mark.parametrize("kind", ["folder", "link"])
def test_force_never_replaces_a_folder_render_did_not_make(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    target = tmp_path / "out" / "twin3" / "seq1_cloudy1"
    user = tmp_path / "cold" / "seq1_cloudy1"
    (user / "localization").mkdir(parents=True)
    (user / "localization" / "places.lst").write_bytes(b"the user's labels\n")
    target.parent.mkdir(parents=True)
    if kind == "folder":
        user.rename(target)
        user = target
    else:
        target.symlink_to(user)
    code = run_render(
        RenderRequest(tmp_path / "out", procedural=3, condition="cloudy", force=True),
        renderer=refuse,
    )
    assert code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1, err
    assert err[0].startswith(f"streamplace: {target}: is not a folder render made"), err
    assert (user / "localization" / "places.lst").read_bytes() == b"the user's labels\n"
    assert target.is_symlink() == (kind == "link")
