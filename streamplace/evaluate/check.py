"""Regression clips: a replay compared with its golden expectations.

A golden file (JSON) pins what the robot believed on a short logged clip:

- ``model_sha256`` and ``settings``: the model file and filter settings it was made with
  (the settings are replayed as stored, unless the caller overrides some);
- ``frames``: per frame, its time, the true room, the posterior (6 decimals) and the
  per-frame, accepted, filtered, lagged and smoothed decisions (room names, "" for none);
- ``figures``: the replay's accuracy figures and acceptance.

:func:`check` replays the clip and lists every frame whose decisions changed (frame, time,
stream, old room, new room), every posterior that moved by more than ``POSTERIOR_TOLERANCE``,
every figure that moved by more than ``FIGURE_TOLERANCE``, and a changed model file.
:func:`write_golden` (``check --update``) rewrites the golden and returns the same list, so
that what changed is said.

Before comparing, the golden is checked against its schema (:mod:`.golden`: NaN, a wrong
room list, missing or retyped fields), against the clip (its ``clip`` name: "golden for
another clip") and against the model's rooms. A truncated clip with fewer complete frames
than its golden is said as such ("truncated clip"), not listed as regressions.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from streamplace.atomic import atomic_file
from streamplace.errors import RecordingError, UsageError
from streamplace.evaluate.golden import PINNED, golden_problem
from streamplace.replay import Clip, ReplayConfig, Summary, replay
from streamplace.replay.frames import FrameResult, ReplayInfo
from streamplace.replay.summary import STREAMS

GOLDEN_FORMAT = "streamplace-golden"
GOLDEN_VERSION = 1
#: Posteriors are pinned to 6 decimals; a change larger than this is reported.
POSTERIOR_TOLERANCE = 2e-6
#: Accuracy figures (fractions) may move by this much before it is reported.
FIGURE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Change:
    """One difference between a replay and its golden."""

    what: str  #: "decision", "posterior", "figure", "model", "frames" or "settings"
    frame: int | None = None
    time_ns: int | None = None
    stream: str = ""
    old: object = None
    new: object = None

    def line(self) -> str:
        if self.what == "decision":
            return (
                f"frame {self.frame} (t={self.time_ns}): {self.stream} "
                f"{self.old or '-'} -> {self.new or '-'}"
            )
        if self.what == "posterior":
            return f"frame {self.frame} (t={self.time_ns}): posterior moved by {self.new:.2g}"
        return f"{self.what} {self.stream}: {self.old} -> {self.new}".replace("  ", " ")


@dataclass(frozen=True)
class CheckReport:
    clip: Path
    golden: Path
    frames: int
    changes: tuple[Change, ...] = field(default_factory=tuple)

    @property
    def ok(self) -> bool:
        return not self.changes


class _Keep(Summary):
    """The summary, plus every frame's result, for the golden."""

    def __init__(self) -> None:
        super().__init__()
        self.results: list[FrameResult] = []
        self.info: ReplayInfo | None = None

    def start(self, info: ReplayInfo) -> None:
        super().start(info)
        self.info = info

    def frame(self, result: FrameResult) -> None:
        super().frame(result)
        self.results.append(result)


def _run(
    clip: Path,
    model: Path,
    config: ReplayConfig,
    old: dict[str, Any] | None,
    golden: Path,
    *,
    update: bool = False,
) -> dict[str, Any]:
    """The replay of ``clip`` as a golden document; ``old``, the golden it is compared
    with, is checked to fit the clip's replay first (:func:`_check_fits`)."""
    keep = _Keep()
    report = replay([clip], model, [keep], config, Clip())
    assert keep.info is not None
    rooms = keep.info.rooms
    decided = {s: keep.decisions(s) for s in PINNED}

    def name(i: int) -> str:
        return rooms[i] if i >= 0 else ""

    frames = []
    for r in keep.results:
        frames.append(
            {
                "frame": r.frame,
                "time_ns": r.log_time_ns,
                "truth": r.truth_label or "",
                "posterior": None
                if r.posterior is None
                else [round(float(p), 6) for p in r.posterior],
                **{s: name(int(decided[s][r.frame])) for s in PINNED},
            }
        )
    figures = keep.figures()
    if old is not None:
        truncated = report.logs[0].truncated if report.logs else None
        _check_fits(old, golden, clip, None if update else list(rooms), frames, truncated)
    return {
        "format": GOLDEN_FORMAT,
        "format_version": GOLDEN_VERSION,
        "clip": clip.name,
        "model_sha256": keep.info.model_sha256,
        "rooms": list(rooms),
        "settings": config.settings(),
        "figures": {
            "accuracy": figures.get("accuracy", {}),
            "acceptance": figures.get("acceptance"),
            "room_changes_per_100_frames": figures["room_changes_per_100_frames"],
        },
        "frames": frames,
    }


def config_from(golden: dict[str, Any], overrides: dict[str, object]) -> ReplayConfig:
    """The replay settings a golden was made with, with ``overrides`` on top."""
    known = {f.name for f in fields(ReplayConfig)}
    # the observation model is an object, not a stored setting (goldens record its name,
    # observation_model, as a result): never taken from a golden's text
    stored = {
        k: v for k, v in golden.get("settings", {}).items() if k in known and k != "observation"
    }
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise UsageError(f"unknown replay settings {unknown}")
    return ReplayConfig(**{**stored, **overrides, "smooth": True})


def read_golden(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UsageError(f"{path}: no such golden file (make it with --update)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise UsageError(f"{path}: not a golden file ({type(exc).__name__}: {exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != GOLDEN_FORMAT:
        raise UsageError(f"{path}: not a streamplace golden file")
    if doc.get("format_version") != GOLDEN_VERSION:
        raise UsageError(
            f"{path}: golden format version {doc.get('format_version')!r} unknown "
            f"(this streamplace reads version {GOLDEN_VERSION})"
        )
    problem = golden_problem(doc)
    if problem is not None:
        raise UsageError(f"{path}: not a valid golden file: {problem}")
    try:
        config_from(doc, {})
    except UsageError as exc:
        raise UsageError(
            f"{path}: not a valid golden file: its replay settings are out of range ({exc})"
        ) from None
    return doc


def _check_fits(
    old: dict[str, Any],
    golden: Path,
    clip: Path,
    rooms: list[str] | None,
    frames: list[dict[str, Any]],
    truncated: str | None,
) -> None:
    """Refuse a golden made for another clip (another name, and frame times that differ),
    one whose rooms are not the model's (``rooms``; None: not checked), and a truncated
    clip that holds fewer frames than its golden: none is a regression to list frame by
    frame."""
    before = old["frames"]
    times = [f["time_ns"] for f in frames[: len(before)]]
    if old["clip"] != clip.name and (
        not before or times != [f["time_ns"] for f in before[: len(times)]]
    ):
        raise UsageError(
            f"{golden}: golden for another clip ({old['clip']}), not {clip.name}: "
            "its frames are at other times; give the clip's own golden"
        )
    if rooms is not None and old["rooms"] != rooms:
        raise UsageError(
            f"{golden}: the golden's rooms {old['rooms']} are not the model's rooms {rooms} "
            "(a golden for another model)"
        )
    if truncated is not None and len(frames) < len(before):
        raise RecordingError(
            f"{clip}: truncated clip ({truncated}): {len(frames)} complete frames of the "
            f"golden's {len(before)}; not compared"
        )


def compare(old: dict[str, Any], new: dict[str, Any]) -> list[Change]:
    """Every difference between two goldens (see the module docstring)."""
    changes: list[Change] = []
    if old.get("model_sha256") != new["model_sha256"]:
        changes.append(Change("model", old=old.get("model_sha256"), new=new["model_sha256"]))
    if old.get("settings") != new["settings"]:
        for key in sorted(set(old.get("settings", {})) | set(new["settings"])):
            a, b = old.get("settings", {}).get(key), new["settings"].get(key)
            if a != b:
                changes.append(Change("settings", stream=key, old=a, new=b))
    before, after = old.get("frames", []), new["frames"]
    if len(before) != len(after):
        changes.append(Change("frames", old=len(before), new=len(after)))
    for a, b in zip(before, after, strict=False):
        for stream in PINNED:
            if a.get(stream) != b[stream]:
                changes.append(
                    Change("decision", b["frame"], b["time_ns"], stream, a.get(stream), b[stream])
                )
        moved = _moved(a.get("posterior"), b["posterior"])
        if moved > POSTERIOR_TOLERANCE:
            changes.append(Change("posterior", b["frame"], b["time_ns"], new=moved))
    old_acc = old.get("figures", {}).get("accuracy", {})
    for stream in STREAMS:
        a, b = old_acc.get(stream), new["figures"]["accuracy"].get(stream)
        if (a is None) != (b is None) or (
            a is not None and b is not None and abs(a - b) > FIGURE_TOLERANCE
        ):
            changes.append(Change("figure", stream=f"accuracy.{stream}", old=a, new=b))
    return changes


def _moved(a: list[float] | None, b: list[float] | None) -> float:
    if a is None or b is None:
        return 0.0 if a is b else math.inf
    if len(a) != len(b):
        return math.inf
    return max((abs(x - y) for x, y in zip(a, b, strict=True)), default=0.0)


def check(
    clip: Path, model: Path, golden: Path, overrides: dict[str, object] | None = None
) -> CheckReport:
    """Replay ``clip`` with ``model`` under the golden's settings (and ``overrides``) and
    compare with ``golden``."""
    old = read_golden(golden)
    new = _run(Path(clip), Path(model), config_from(old, overrides or {}), old, Path(golden))
    return CheckReport(Path(clip), Path(golden), len(new["frames"]), tuple(compare(old, new)))


def write_golden(
    clip: Path,
    model: Path,
    golden: Path,
    overrides: dict[str, object] | None = None,
) -> CheckReport:
    """Replay ``clip`` and (re)write ``golden``; the report lists what changed against the
    golden that was there (nothing, for a new one)."""
    golden = Path(golden)
    old: dict[str, Any] | None = read_golden(golden) if golden.exists() else None
    base = config_from(old or {}, overrides or {})
    new = _run(Path(clip), Path(model), base, old, golden, update=True)
    changes = compare(old, new) if old is not None else []
    with atomic_file(golden) as stream:
        stream.write((json.dumps(new, indent=1, sort_keys=True) + "\n").encode())
    return CheckReport(Path(clip), golden, len(new["frames"]), tuple(changes))
