"""Make the short clips in ``recordings/``, their model and their golden expectations.

    python tools/make_recordings.py            # rewrites everything in recordings/

Two kinds of clips, all from the procedural twin lab twin3 (never from real COLD label
files):

- **render clips** (``CLIPS``), described by ``<clip>.json``: the ``info`` summary and a
  digest of every frame's JPEG bytes (of the committed file: the same bytes again only on
  a machine like this one). ``tests/test_recordings.py`` renders the clip again and
  compares the summary exactly and the decoded pixels within a tolerance (docs/design.md's
  "What 'same bytes' means"), so that a change to the renderer, the packer or the reader
  fails it on any CPU;
- **regression clips** (``REGRESSION``): short cuts of test drives (doorway crossings in both
  directions, a turn in place, a night run, a gap of minutes), replayed through
  ``recordings/model.safetensors`` (trained on another drive of the lab, the training
  drive of ``streamplace demo``) and pinned by ``<clip>.golden.json``, which
  ``streamplace check`` compares a replay with.

When to regenerate: only when a change is *meant* to alter what the robot sees or believes
(the renderer, the classifier, the filter). Then run this script, and review the diff of the
goldens (``git diff recordings/*.golden.json``, or ``streamplace check ... --update``, which
lists each changed decision) before committing: every changed decision should be one the
change explains.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import tempfile
from pathlib import Path
from typing import Any

import click

from streamplace.logs import iter_frames
from streamplace.logs.info import summarize
from streamplace.logs.pack import pack
from streamplace.twin import RenderRequest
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
        folder, _ = render_sequence(RenderRequest(Path("."), progress=False, **render))
        pack([folder], log, force=True, progress=False)
    return golden(log, render)


#: The drives the regression clips come from, rendered like the demo's (1 frame in 2).
TRAIN_DRIVE: dict[str, Any] = {
    "procedural": 3,
    "sequence": 1,
    "condition": "cloudy",
    "run": 1,
    "every": 2,
}
TEST_DRIVES: dict[str, dict[str, Any]] = {
    "cloudy2": {"procedural": 3, "sequence": 1, "condition": "cloudy", "run": 2, "every": 2},
    "night2": {"procedural": 3, "sequence": 1, "condition": "night", "run": 2, "every": 2},
}
#: clip name -> (test drive, frame ranges [start, stop) of that drive's log)
REGRESSION: dict[str, tuple[str, list[tuple[int, int]]]] = {
    "twin3-doorway-in": ("cloudy2", [(134, 166)]),  # corridor -> printer area at 150
    "twin3-doorway-out": ("cloudy2", [(195, 227)]),  # printer area -> corridor at 211
    "twin3-turn-in-place": ("cloudy2", [(46, 80)]),  # turning on the spot, at a doorway
    "twin3-night": ("night2", [(262, 294)]),  # corridor -> office at 278, at night
    "twin3-gap": ("cloudy2", [(0, 20), (340, 360)]),  # two minutes without frames
}
MODEL = "model.safetensors"


def cut(log: Path, ranges: list[tuple[int, int]], out: Path) -> None:
    """A log of the frames of ``log`` in ``ranges`` (and their odometry), one sequence."""
    from streamplace.logs import (
        SEQUENCE_METADATA,
        FrameRecord,
        SequenceMeta,
        create_log,
        read_metadata,
    )

    metadata = read_metadata(log)
    meta = dict(metadata)[SEQUENCE_METADATA]
    keep = [f for f in iter_frames(log, metadata) if any(a <= f.index < b for a, b in ranges)]
    odometry = sorted(
        {(f.odom_time_ns, f.odom) for f in keep if f.odom is not None and f.odom_time_ns}
    )
    records = [FrameRecord(f.log_time_ns, f.jpeg, f.pose, f.label, f.image_name) for f in keep]
    sequence = SequenceMeta(
        meta["dataset"], meta["lab"], meta["sequence"], meta["condition"], meta["part"], ""
    )
    with create_log(out, force=True) as writer:
        writer.add_sequence(sequence, records, [(t, p) for t, p in odometry if t is not None])


def make_regression(out: Path) -> None:
    from streamplace.classifier.configs import DBNConfig, TrainConfig
    from streamplace.classifier.training import train_model
    from streamplace.cli.process import setup_torch
    from streamplace.evaluate.check import write_golden

    setup_torch(1)  # the same model bytes on any machine of this kind
    with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp):
        logs: dict[str, Path] = {}
        for name, render in {"train": TRAIN_DRIVE, **TEST_DRIVES}.items():
            folder, _ = render_sequence(RenderRequest(Path("."), progress=False, **render))
            logs[name] = Path(tmp) / f"{name}.mcap"
            pack([folder], logs[name], force=True, progress=False)
        model = out / MODEL
        train_model([logs["train"]], model, TrainConfig(dbn=DBNConfig(seed=0)), force=True)
        for clip, (drive, ranges) in REGRESSION.items():
            log = out / f"{clip}.mcap"
            cut(logs[drive], ranges, log)
            report = write_golden(log, model, out / f"{clip}.golden.json")
            print(f"{clip}: {report.frames} frames, {len(report.changes)} change(s)")


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
def main() -> None:
    """Make the short clips in recordings/, their model and their golden expectations:
    rewrites everything in recordings/. Only when a change is meant to alter what the robot
    sees or believes; then review the goldens' diff (git diff recordings/*.golden.json)
    before committing."""
    RECORDINGS.mkdir(exist_ok=True)
    for name, render in CLIPS.items():
        doc = make(name, render, RECORDINGS)
        (RECORDINGS / f"{name}.json").write_text(json.dumps(doc, indent=2) + "\n")
        print(f"{name}: {doc['frames']} frames, {doc['labels']}")
    make_regression(RECORDINGS)


if __name__ == "__main__":
    main()
