"""Forged output-folder markers (streamplace.outdir) over a folder of a person's files: the
strategies of the property tests of evaluate's report folder and the demo's work folder.

A forger writes what a hand-edited marker can hold: entries naming the person's files, with
those files' own SHA-256, other digests, entries copied from a genuine marker of another
folder, subfolders of theirs, paths reaching out of the folder, the older format's
``pending`` list, and broken shapes."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from hypothesis import strategies as st

#: Entry names reaching out of the folder, or naming it.
TRAVERSALS = ("../outside.txt", "..", ".", "", "/etc/hostname", "figures/../notes.txt")


def person_files(names: list[str]) -> st.SearchStrategy[dict[str, bytes]]:
    """Some of ``names`` (paths in the folder), each with a person's bytes."""
    return st.lists(st.sampled_from(names), min_size=1, unique=True).map(
        lambda chosen: {n: f"a person's {n}\n".encode() for n in chosen}
    )


def forged_marker(
    owner: str, person: dict[str, bytes], genuine: dict[str, Any]
) -> st.SearchStrategy[dict[str, Any]]:
    """A marker of ``owner`` that claims each of the ``person``'s files in some way (pending,
    its own SHA-256, a seal copied from ``genuine``, a real marker of another folder, or a
    made-up digest), claims subfolders and paths out of the folder, in the current shape
    or the older format's."""
    seals: list[str] = []
    for entries in (genuine.get("files"), genuine.get("folders")):
        for value in entries.values() if isinstance(entries, dict) else ():
            seals += [value] if isinstance(value, str) else list(value)
    names = sorted(person)
    claim = st.sampled_from(["pending", "sha", "seal", "made-up", "none"])
    hexes = st.text(alphabet="0123456789abcdef", min_size=64, max_size=64)
    folder_names = st.lists(
        st.sampled_from(["figures", "cache", "twin", "report", *TRAVERSALS]), max_size=3
    )

    def build(
        claims: tuple[str, ...], old: bool, folders: list[str], seal: str, other: str
    ) -> dict[str, Any]:
        proof = {
            "sha": lambda n: hashlib.sha256(person[n]).hexdigest(),
            "seal": lambda n: seal,
            "made-up": lambda n: other,
        }
        files = {n: proof[c](n) for n, c in zip(names, claims, strict=True) if c in proof}
        files.update({t: other for t in TRAVERSALS[:2]})
        pending = [n for n, c in zip(names, claims, strict=True) if c == "pending"]
        if old:  # format 1: plain digests, a list of folders, a pending list
            return {
                "format": 1,
                "owner": owner,
                "files": files,
                "folders": folders,
                "pending": [*pending, TRAVERSALS[0]],
            }
        return {
            "format": 2,
            "owner": owner,
            "files": {n: [d] for n, d in files.items()},
            "folders": {f: seal for f in folders},
            "pending": pending,
        }

    return st.builds(
        build,
        st.tuples(*(claim for _ in names)),
        st.booleans(),
        folder_names,
        st.sampled_from(seals or ["0" * 64]),
        hexes,
    )


def plant(folder: Path, files: dict[str, bytes], marker: Path, doc: dict[str, Any]) -> None:
    """Write the person's ``files`` into ``folder`` and the forged marker ``doc``."""
    for name, data in files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(data)
    marker.write_text(json.dumps(doc))


def unchanged(folder: Path, files: dict[str, bytes]) -> list[str]:
    """The person's files whose bytes changed or that are gone (none, if all is well)."""
    return [
        n
        for n, data in files.items()
        if not (folder / n).is_file() or (folder / n).read_bytes() != data
    ]
