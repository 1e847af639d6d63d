"""The output folder's ownership (streamplace.outdir): its marker, sealed, and what was
written; a marker edited, copied or left by an older streamplace proves nothing."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

import streamplace.outdir as outdir
from streamplace.atomic import atomic_file, before_commit, file_sha256, refuse_inputs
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


def _write(folder: Path, owner: str, path: Path, data: bytes) -> None:
    """Write ``path`` as a command does: atomically, while its folder is sealing."""
    with outdir.sealing(folder, owner), atomic_file(path) as stream:
        stream.write(data)


def test_what_was_written_is_ours_until_it_changes(tmp_path) -> None:
    outdir.claim_folder(tmp_path, "tool")
    out = tmp_path / "out.txt"
    outdir.reserve(tmp_path, "tool", files=[out], folders=[tmp_path / "cache"])
    assert not outdir.is_ours(tmp_path, "tool", out)  # meant to be written is not written
    _write(tmp_path, "tool", out, b"ours")
    assert outdir.is_ours(tmp_path, "tool", out)
    _write(tmp_path, "tool", out, b"ours again")  # its own file is replaced
    outdir.record(tmp_path, "tool", [out])
    assert outdir.is_ours(tmp_path, "tool", out)
    assert outdir.is_ours(tmp_path, "tool", tmp_path / "cache" / "deep" / "entry.json")
    out.write_bytes(b"edited by a person")
    assert not outdir.is_ours(tmp_path, "tool", out)
    assert not outdir.is_ours(tmp_path, "tool", tmp_path.parent / "elsewhere.txt")


def test_an_interrupted_runs_reserved_name_taken_by_a_person_is_not_ours(tmp_path) -> None:
    """A name reserved by a run that stopped before writing it: a file put there later is
    the person's, and the next run refuses it rather than replacing it."""
    outdir.claim_folder(tmp_path, "tool")
    late = tmp_path / "report.md"
    outdir.reserve(tmp_path, "tool", files=[late])
    late.write_bytes(b"a person's")
    assert not outdir.is_ours(tmp_path, "tool", late)
    with pytest.raises(UsageError, match="report.md: not written by tool"):
        outdir.reserve(tmp_path, "tool", files=[late])
    assert late.read_bytes() == b"a person's"


def test_a_file_appearing_under_a_reserved_name_while_sealing_is_not_replaced(tmp_path) -> None:
    outdir.claim_folder(tmp_path, "tool")
    out = tmp_path / "out.txt"
    outdir.reserve(tmp_path, "tool", files=[out])
    out.write_bytes(b"a person's, put there meanwhile")
    with pytest.raises(UsageError, match="out.txt: not written by tool"):
        _write(tmp_path, "tool", out, b"ours")
    assert out.read_bytes() == b"a person's, put there meanwhile"
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".partial")] == []


def test_a_seal_made_before_the_rename_keeps_the_earlier_bytes_ours(tmp_path) -> None:
    """Stopped between sealing the new bytes and the rename, the file still holds the
    earlier bytes the command wrote: both are its own until :func:`record`."""
    outdir.claim_folder(tmp_path, "tool")
    out = tmp_path / "out.txt"
    outdir.reserve(tmp_path, "tool", files=[out])
    _write(tmp_path, "tool", out, b"first")

    def stop(tmp: Path, path: Path) -> None:
        raise KeyboardInterrupt

    with (
        pytest.raises(KeyboardInterrupt),
        outdir.sealing(tmp_path, "tool"),
        before_commit(stop),
        atomic_file(out) as stream,
    ):
        stream.write(b"second")
    assert out.read_bytes() == b"first" and outdir.is_ours(tmp_path, "tool", out)


def test_a_removed_file_is_forgotten(tmp_path) -> None:
    outdir.claim_folder(tmp_path, "tool")
    out = tmp_path / "old.png"
    outdir.reserve(tmp_path, "tool", files=[out])
    _write(tmp_path, "tool", out, b"ours")
    out.unlink()
    outdir.record(tmp_path, "tool", [], removed=[out])
    out.write_bytes(b"ours")  # the same bytes, put there by someone else
    assert not outdir.is_ours(tmp_path, "tool", out)


def test_a_damaged_marker_makes_nothing_ours(tmp_path) -> None:
    outdir.claim_folder(tmp_path, "tool")
    out = tmp_path / "out.txt"
    outdir.reserve(tmp_path, "tool", files=[out])
    _write(tmp_path, "tool", out, b"ours")
    outdir.marker_path(tmp_path, "tool").write_text('{"owner": "tool", "files": 3}')
    assert not outdir.is_ours(tmp_path, "tool", out)
    with pytest.raises(UsageError, match="holds files tool did not write"):
        outdir.claim_folder(tmp_path, "tool")


def _marker(folder: Path) -> dict[str, Any]:
    doc: dict[str, Any] = json.loads(outdir.marker_path(folder, "tool").read_text())
    return doc


def _forge(folder: Path, doc: dict[str, Any]) -> None:
    outdir.marker_path(folder, "tool").write_text(json.dumps(doc))


def test_a_hand_written_entry_proves_nothing(tmp_path) -> None:
    """A person lists their own file, with its SHA-256, or their folder, in the marker."""
    outdir.claim_folder(tmp_path, "tool")
    outdir.reserve(tmp_path, "tool")
    (tmp_path / "figures").mkdir()
    mine = tmp_path / "figures" / "mine.png"
    mine.write_bytes(b"a person's figure")
    notes = tmp_path / "notes.md"
    notes.write_bytes(b"a person's notes")
    doc = _marker(tmp_path)
    sha = file_sha256(notes)
    doc["files"] = {"notes.md": [sha, "0" * 64], "figures/mine.png": [file_sha256(mine)]}
    doc["folders"] = {"figures": sha, ".": sha, "": sha}
    _forge(tmp_path, doc)
    for path in (notes, mine, tmp_path / "figures"):
        assert not outdir.is_ours(tmp_path, "tool", path)
    with pytest.raises(UsageError, match="notes.md: not written by tool"):
        outdir.reserve(tmp_path, "tool", files=[notes])


def test_entries_copied_from_another_folder_prove_nothing_here(tmp_path) -> None:
    one, two = tmp_path / "one", tmp_path / "two"
    for folder in (one, two):
        outdir.claim_folder(folder, "tool")
        outdir.reserve(folder, "tool", folders=[folder / "cache"])
    _write(one, "tool", one / "out.txt", b"the same bytes")
    (two / "out.txt").write_bytes(b"the same bytes")  # a person's copy
    (two / "cache").mkdir()
    (two / "cache" / "x").write_bytes(b"")
    assert outdir.is_ours(two, "tool", two / "cache" / "x")  # two's own cache
    shutil.copy(outdir.marker_path(one, "tool"), outdir.marker_path(two, "tool"))
    assert not outdir.is_ours(two, "tool", two / "out.txt")
    assert not outdir.is_ours(two, "tool", two / "cache" / "x")
    with pytest.raises(UsageError, match=rf"out.txt: .*made in {one}: a moved or copied folder"):
        outdir.reserve(two, "tool", files=[two / "out.txt"])


def test_another_key_makes_nothing_ours(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Another user's (or machine's) outputs are not this one's."""
    outdir.claim_folder(tmp_path, "tool")
    out = tmp_path / "out.txt"
    outdir.reserve(tmp_path, "tool", files=[out])
    _write(tmp_path, "tool", out, b"ours")
    monkeypatch.setenv(outdir.STATE_ENV, str(tmp_path.parent / f"{tmp_path.name}-other-state"))
    assert not outdir.is_ours(tmp_path, "tool", out)


def test_the_key_is_made_once_private_and_a_damaged_one_is_refused(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    state = tmp_path / "state"
    monkeypatch.setenv(outdir.STATE_ENV, str(state))
    work = tmp_path / "work"
    outdir.claim_folder(work, "tool")
    outdir.reserve(work, "tool", folders=[work / "cache"])
    key = outdir.key_path()
    assert key == state / "outputs.key" and len(key.read_bytes()) == 32
    assert key.stat().st_mode & 0o077 == 0
    monkeypatch.setenv(outdir.STATE_ENV, str(tmp_path / "damaged"))
    (tmp_path / "damaged").mkdir()
    (tmp_path / "damaged" / "outputs.key").write_bytes(b"short")
    with pytest.raises(UsageError, match=r"outputs.key: not a key of 32 bytes"):
        outdir.reserve(work, "tool", folders=[work / "cache"])
    blocked = tmp_path / "blocked"
    blocked.write_bytes(b"a file, not a folder")
    monkeypatch.setenv(outdir.STATE_ENV, str(blocked))
    with pytest.raises(UsageError, match=r"cannot keep the key .*STREAMPLACE_STATE_DIR"):
        outdir.reserve(work, "tool", folders=[work / "cache"])
    assert (tmp_path / "damaged" / "outputs.key").read_bytes() == b"short"


def test_an_older_marker_proves_nothing_and_says_so(tmp_path) -> None:
    (tmp_path / "report.md").write_bytes(b"# written by an older streamplace\n")
    digest = file_sha256(tmp_path / "report.md")
    old = {"format": 1, "owner": "tool", "files": {"report.md": digest}, "folders": []}
    outdir.marker_path(tmp_path, "tool").write_text(json.dumps({**old, "pending": []}))
    with pytest.raises(UsageError, match=r"report.md\) \(its marker is an older streamplace"):
        outdir.claim_folder(tmp_path, "tool")
    outdir.claim_folder(tmp_path, "tool", force=True)
    assert not outdir.is_ours(tmp_path, "tool", tmp_path / "report.md")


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
