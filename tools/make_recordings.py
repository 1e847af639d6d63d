"""Make the short clips in ``recordings/`` and their golden expectations.

    python tools/make_recordings.py            # rewrites recordings/*.mcap and *.json

Each clip is rendered from a procedural twin lab (never from real COLD label files), packed
with ``streamplace pack``, and described by a JSON file that ``tests/test_recordings.py``
holds the code to: the ``info`` summary and a digest of every frame's JPEG bytes, so that a
change to the renderer, the packer or the reader shows up as a failing test.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import tempfile
from pathlib import Path
from typing import Any

from streamplace.logs import iter_frames
from streamplace.logs.info import summarize
from streamplace.logs.pack import pack
from streamplace.twin.job import render_sequence

RECORDINGS = Path(__file__).resolve().parent.parent / "recordings"

#: name -> render arguments. Short: a few MB in the repository.
CLIPS: dict[str, dict[str, Any]] = {
    "twin3-seq3_night1-clip": {
        "procedural": 3,
        "sequence": 3,
        "condition": "night",
        "start": 200,
        "every": 4,
        "max_frames": 60,
    },
}


def golden(log: Path, render: dict[str, Any]) -> dict[str, Any]:
    summary = summarize(log)
    digest = hashlib.sha256()
    for frame in iter_frames(log):
        digest.update(hashlib.sha256(frame.jpeg).digest())
    return {
        "render": render,
        "frames": summary.frames,
        "duration_s": round(summary.duration_s, 6),
        "labels": summary.labels,
        "topics": {t.topic: t.messages for t in summary.topics},
        "jpeg_sha256": digest.hexdigest(),
    }


def make(name: str, render: dict[str, Any], out: Path) -> dict[str, Any]:
    log = (out / f"{name}.mcap").resolve()
    with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp):
        # Relative paths, so the log's "source" metadata (and so its bytes) do not depend on
        # where the temporary folder happens to be.
        folder, _ = render_sequence(Path("."), progress=False, **render)
        pack([folder], log, force=True, progress=False)
    return golden(log, render)


def main() -> None:
    RECORDINGS.mkdir(exist_ok=True)
    for name, render in CLIPS.items():
        doc = make(name, render, RECORDINGS)
        (RECORDINGS / f"{name}.json").write_text(json.dumps(doc, indent=2) + "\n")
        print(f"{name}: {doc['frames']} frames, {doc['labels']}")


if __name__ == "__main__":
    main()
