"""The report folder's ownership (streamplace.outdir): its marker and what was written."""

from __future__ import annotations

import pytest

import streamplace.outdir as outdir
from streamplace.atomic import refuse_inputs
from streamplace.errors import UsageError


def test_a_new_or_empty_folder_is_claimed_and_marked_at_the_first_reserve(tmp_path) -> None:
    new = tmp_path / "a" / "b"
    outdir.claim_folder(new, "tool")
    assert new.is_dir() and not outdir.marker_path(new, "tool").exists()
    outdir.reserve(new, "tool", files=[new / "x.txt"])
    assert outdir.marker_path(new, "tool").is_file()
    empty = tmp_path / "empty"
    empty.mkdir()
    outdir.claim_folder(empty, "tool")
    outdir.reserve(empty, "tool")
    outdir.claim_folder(empty, "tool")  # its own folder again
    assert [p.name for p in empty.iterdir()] == [".streamplace-tool.json"]


def test_a_refused_reserve_leaves_no_marker(tmp_path) -> None:
    (tmp_path / "mine.txt").write_bytes(b"user")
    outdir.claim_folder(tmp_path, "tool", force=True)
    with pytest.raises(UsageError, match="mine.txt: not written by tool"):
        outdir.reserve(tmp_path, "tool", files=[tmp_path / "new.txt", tmp_path / "mine.txt"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.txt"]


def test_a_folder_of_other_files_needs_force_and_they_stay_not_ours(tmp_path) -> None:
    (tmp_path / "x.txt").write_bytes(b"x")
    with pytest.raises(UsageError, match="holds files tool did not write"):
        outdir.claim_folder(tmp_path, "tool")
    assert not outdir.marker_path(tmp_path, "tool").exists()
    outdir.claim_folder(tmp_path, "tool", force=True)
    assert not outdir.is_ours(tmp_path, "tool", tmp_path / "x.txt")
    with pytest.raises(UsageError, match="x.txt: not written by tool"):
        outdir.reserve(tmp_path, "tool", files=[tmp_path / "x.txt"])
    assert (tmp_path / "x.txt").read_bytes() == b"x"


def test_another_owners_marker_does_not_make_the_folder_ours(tmp_path) -> None:
    outdir.claim_folder(tmp_path, "demo")
    outdir.reserve(tmp_path, "demo")
    with pytest.raises(UsageError, match="holds files tool did not write"):
        outdir.claim_folder(tmp_path, "tool")


def test_what_was_written_is_ours_until_it_changes(tmp_path) -> None:
    outdir.claim_folder(tmp_path, "tool")
    out = tmp_path / "out.txt"
    outdir.reserve(tmp_path, "tool", files=[out], folders=[tmp_path / "cache"])
    assert outdir.is_ours(tmp_path, "tool", out)  # being written
    out.write_bytes(b"ours")
    outdir.record(tmp_path, "tool", [out])
    assert outdir.is_ours(tmp_path, "tool", out)
    assert outdir.is_ours(tmp_path, "tool", tmp_path / "cache" / "deep" / "entry.json")
    out.write_bytes(b"edited by a person")
    assert not outdir.is_ours(tmp_path, "tool", out)
    assert not outdir.is_ours(tmp_path, "tool", tmp_path.parent / "elsewhere.txt")


def test_reserved_and_not_written_is_no_longer_ours(tmp_path) -> None:
    outdir.claim_folder(tmp_path, "tool")
    late = tmp_path / "late.png"
    outdir.reserve(tmp_path, "tool", files=[late])
    outdir.record(tmp_path, "tool", [])
    late.write_bytes(b"a person's")
    assert not outdir.is_ours(tmp_path, "tool", late)


def test_a_removed_file_is_forgotten(tmp_path) -> None:
    outdir.claim_folder(tmp_path, "tool")
    out = tmp_path / "old.png"
    outdir.reserve(tmp_path, "tool", files=[out])
    out.write_bytes(b"ours")
    outdir.record(tmp_path, "tool", [out])
    out.unlink()
    outdir.record(tmp_path, "tool", [], removed=[out])
    out.write_bytes(b"ours")  # the same bytes, put there by someone else
    assert not outdir.is_ours(tmp_path, "tool", out)


def test_a_damaged_marker_makes_nothing_ours(tmp_path) -> None:
    outdir.claim_folder(tmp_path, "tool")
    out = tmp_path / "out.txt"
    outdir.reserve(tmp_path, "tool", files=[out])
    out.write_bytes(b"ours")
    outdir.record(tmp_path, "tool", [out])
    outdir.marker_path(tmp_path, "tool").write_text('{"owner": "tool", "files": 3}')
    assert not outdir.is_ours(tmp_path, "tool", out)
    with pytest.raises(UsageError, match="holds files tool did not write"):
        outdir.claim_folder(tmp_path, "tool")


def test_an_output_folder_reaching_an_input_through_a_symlink_is_refused(tmp_path) -> None:
    logs = tmp_path / "logs"
    logs.mkdir()
    link = tmp_path / "link"
    link.symlink_to(logs, target_is_directory=True)
    with pytest.raises(UsageError, match=r"link: the output folder is also an input \(.*logs\)"):
        refuse_inputs(link, [logs], "output folder")
    refuse_inputs(tmp_path / "other", [logs], "output folder")


def test_a_file_is_not_a_folder(tmp_path) -> None:
    (tmp_path / "f").write_bytes(b"")
    with pytest.raises(UsageError, match="f: not a folder"):
        outdir.claim_folder(tmp_path / "f", "tool")
