"""Folders a command owns (streamplace.outdir): taken when new, empty or marked as the
command's (or with force), and no file in them the command did not write is ever taken."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from streamplace.errors import UsageError
from streamplace.outdir import claim

BY = "streamplace test"


def test_a_new_folder_is_made_and_marked_at_the_first_take(tmp_path: Path) -> None:
    folder = tmp_path / "a" / "b"
    owned = claim(folder, marker_name=".mark", by=BY)
    assert folder.is_dir() and not (folder / ".mark").exists()
    owned.take(folder / "x.txt", folder / "sub")
    doc = json.loads((folder / ".mark").read_text())
    assert doc["by"] == BY and doc["files"] == ["sub", "x.txt"]
    assert owned.owned(folder / "x.txt") and owned.owned(folder / "sub" / "deep" / "y")
    assert not owned.owned(folder / "other.txt")
    again = claim(folder, marker_name=".mark", by=BY)  # made by us: taken again, no force
    assert again.owned(folder / "x.txt")
    (folder / "x.txt").write_text("ours")
    again.take(folder / "x.txt")  # ours: may be written again


def test_a_folder_with_files_of_someone_else_is_refused(tmp_path: Path) -> None:
    (tmp_path / "mine.txt").write_bytes(b"user")
    with pytest.raises(UsageError, match="is not empty and was not made by streamplace test"):
        claim(tmp_path, marker_name=".mark", by=BY)
    owned = claim(tmp_path, force=True, marker_name=".mark", by=BY)
    owned.take(tmp_path / "new.txt")
    with pytest.raises(UsageError, match="mine.txt: was not written by streamplace test"):
        owned.take(tmp_path / "other.txt", tmp_path / "mine.txt")
    assert not owned.owned(tmp_path / "other.txt")  # nothing of a refused take is recorded
    assert (tmp_path / "mine.txt").read_bytes() == b"user"


@pytest.mark.parametrize(
    ("marker", "message"),
    [
        ("{not json", "damaged marker file"),
        (json.dumps({"format": "streamplace-folder", "by": "another", "files": []}), "not a"),
        (json.dumps({"format": "streamplace-folder", "by": BY, "files": [1]}), "not a"),
    ],
)
def test_a_marker_of_another_or_damaged_is_refused(
    tmp_path: Path, marker: str, message: str
) -> None:
    (tmp_path / ".mark").write_text(marker)
    with pytest.raises(UsageError, match=message):
        claim(tmp_path, force=True, marker_name=".mark", by=BY)


def test_a_file_or_a_link_is_not_a_folder_to_claim(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(UsageError, match="cannot make the work folder: is not a folder"):
        claim(tmp_path / "file", marker_name=".mark", by=BY)
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / ".mark").symlink_to(tmp_path / "file")
    with pytest.raises(UsageError, match="is not a marker file"):
        claim(tmp_path / "d", force=True, marker_name=".mark", by=BY)
    owned = claim(tmp_path / "e", marker_name=".mark", by=BY)
    (tmp_path / "e" / "link").symlink_to(tmp_path / "file")
    with pytest.raises(UsageError, match="link: was not written"):
        owned.take(tmp_path / "e" / "link")
