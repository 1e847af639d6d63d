"""Regression clips: a replay compared with its golden expectations.

A golden file (JSON) pins what the robot believed on a short logged clip:

- ``model_sha256`` and ``settings``: the model file and filter settings it was made with
  (the settings are replayed as stored, unless the caller overrides some; a golden whose
  settings lack ``localization``, pinned before the replay localized, replays without it;
  one whose localization lacks ``islands``, pinned before islands, replays one; one that
  lacks ``relocation``, pinned before it, replays with drawn particles weighed as moved
  ones: ``relocation = inject``; the settings are compared as replayed, these implied
  values filled in);
- ``frames``: per frame, its time, the true room, the posterior (6 decimals) and the
  per-frame, accepted, filtered, lagged and smoothed decisions (room names, "" for none);
- ``figures``: the replay's accuracy figures and acceptance.

:func:`check` replays the clip and lists every frame whose decisions changed (frame, time,
stream, old room, new room), every posterior that moved by more than ``POSTERIOR_TOLERANCE``,
every figure that moved by more than ``FIGURE_TOLERANCE``, and a changed model file.
:func:`write_golden` (``check --update``) rewrites the golden and returns the same list,
with every frame whose true room changed (a relabelled clip, which :func:`check` refuses),
so that what changed is said.

Before comparing, the golden is checked against its schema (:mod:`.golden`: NaN, a wrong
room list, missing or retyped fields), against the clip ("golden for another clip", see
:func:`_another_clip`), against the model's rooms, and against the clip's labels (the
golden's ``truth`` per frame). A truncated clip with fewer complete frames than its golden
is said as such ("truncated clip"), not listed as regressions.

A golden names its clip (``clip``, the file name) and records the SHA-256 of the clip's
bytes (``clip_sha256``; goldens of earlier versions lack it). The bytes decide: the clip
they hash to is the golden's, under any name and in any folder. A clip with other bytes is
the golden's only under the golden's clip name and with the golden's frame times (the clip
re-packed or edited: what changed is listed); under another name it is another clip, even
at the same times. A golden without ``clip_sha256`` is the golden of a clip under its
name, or under another name at its frame times, as before.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from streamplace.atomic import atomic_file, file_sha256
from streamplace.errors import RecordingError, UsageError
from streamplace.evaluate.golden import PINNED, golden_problem
from streamplace.replay import Clip, ReplayConfig, Summary, replay
from streamplace.replay.frames import FrameResult, ReplayInfo
from streamplace.replay.summary import STREAMS
from streamplace.temporal.localization import LocalizationConfig

GOLDEN_FORMAT = "streamplace-golden"
GOLDEN_VERSION = 1
#: Posteriors are pinned to 6 decimals; a change larger than this is reported.
POSTERIOR_TOLERANCE = 2e-6
#: Accuracy figures (fractions) may move by this much before it is reported.
FIGURE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Change:
    """One difference between a replay and its golden."""

    #: "decision", "truth", "posterior", "figure", "model", "frames" or "settings"
    what: str
    frame: int | None = None
    time_ns: int | None = None
    stream: str = ""
    old: object = None
    new: object = None

    def line(self) -> str:
        if self.what in ("decision", "truth"):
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
    digest = _clip_sha256(clip)
    if old is not None:
        truncated = report.logs[0].truncated if report.logs else None
        _check_fits(old, golden, clip, digest, list(rooms), frames, truncated, update=update)
    return {
        "format": GOLDEN_FORMAT,
        "format_version": GOLDEN_VERSION,
        "clip": clip.name,
        "clip_sha256": digest,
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
    if isinstance(stored.get("localization"), dict):  # stored as its fields (JSON)
        stored["localization"] = _pinned_localization(stored["localization"])
    elif "settings" in golden and "localization" not in stored:  # pinned before the
        stored["localization"] = None  # replay localized: it did not (a new golden does)
    return ReplayConfig(**{**stored, **overrides, "smooth": True})


def _pinned_localization(pinned: dict[str, Any]) -> LocalizationConfig:
    """A golden's localization fields, with what a golden pinned before a field implies
    (module docstring)."""
    before = {"islands": 1, "relocation": pinned.get("inject", LocalizationConfig.inject)}
    return LocalizationConfig(**{**before, **pinned})


def _replayed_settings(golden: dict[str, Any]) -> dict[str, Any]:
    """The settings a golden states, its localization as it replays (the implied fields
    filled in): what a replay under them states again."""
    settings = dict(golden.get("settings", {}))
    if isinstance(settings.get("localization"), dict):
        settings["localization"] = _pinned_localization(settings["localization"]).as_dict()
    return settings


def read_golden(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UsageError(
            f"{path}: no such golden file (make it with {{update}})", "update"
        ) from None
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


def _clip_sha256(clip: Path) -> str:
    """The SHA-256 of the clip's bytes (read once more, after its replay)."""
    try:
        return file_sha256(clip)
    except OSError as exc:
        raise RecordingError(f"{clip}: cannot be read ({exc.strerror or exc})") from None


def _check_fits(
    old: dict[str, Any],
    golden: Path,
    clip: Path,
    digest: str,
    rooms: list[str],
    frames: list[dict[str, Any]],
    truncated: str | None,
    *,
    update: bool,
) -> None:
    """Refuse a golden made for another clip (:func:`_another_clip`); unless ``update``
    (which rewrites them), one whose rooms are not the model's ``rooms`` and one whose truth
    is not the clip's labels; and a truncated clip that holds fewer frames than its golden:
    none is a regression to list frame by frame."""
    before = old["frames"]
    reason = _another_clip(old, clip, digest, frames)
    if reason is not None:
        raise UsageError(f"{golden}: {reason}; give the clip's own golden")
    if not update and old["rooms"] != rooms:
        raise UsageError(
            f"{golden}: the golden's rooms {old['rooms']} are not the model's rooms {rooms} "
            "(a golden for another model)"
        )
    if not update:
        _check_truth(old, golden, clip, frames)
    if truncated is not None and len(frames) < len(before):
        raise RecordingError(
            f"{clip}: truncated clip ({truncated}): {len(frames)} complete frames of the "
            f"golden's {len(before)}; not compared"
        )


def _another_clip(
    old: dict[str, Any], clip: Path, digest: str, frames: list[dict[str, Any]]
) -> str | None:
    """Why ``clip`` (its bytes hash to ``digest``, its replay gave ``frames``) is not the
    clip the golden ``old`` was made for; None: it is.

    The bytes the golden recorded (``clip_sha256``) make it the golden's clip whatever its
    name. Other bytes are the golden's clip changed (compared, and what changed listed) only
    at the golden's frame times (those of the frames both hold) and under the golden's clip
    name; a golden without ``clip_sha256`` also takes another name at its frame times."""
    recorded = old.get("clip_sha256")
    if recorded == digest:
        return None
    same_name = old["clip"] == clip.name
    given = clip.name if not same_name else str(clip)
    before = old["frames"]
    times = [f["time_ns"] for f in frames[: len(before)]]
    if times != [f["time_ns"] for f in before[: len(times)]]:
        return (
            f"golden for another clip ({old['clip']}), not {given}: its frames are at other times"
        )
    if same_name:
        return None
    if recorded is not None:
        return (
            f"golden for another clip ({old['clip']}, SHA-256 {recorded[:12]}), not {given} "
            f"(SHA-256 {digest[:12]}): other bytes at the same frame times"
        )
    if not before:
        return f"golden for another clip ({old['clip']}), not {given}: it pins no frames"
    return None


def _check_truth(
    old: dict[str, Any], golden: Path, clip: Path, frames: list[dict[str, Any]]
) -> None:
    """Refuse a golden whose true room of a frame is not the clip's label of it: its
    accuracy figures were measured against other labels."""
    pairs = list(zip(old["frames"], frames, strict=False))
    differ = [(a, b) for a, b in pairs if a["truth"] != b["truth"]]
    if not differ:
        return
    a, b = differ[0]
    raise UsageError(
        f"{golden}: the golden's truth is not the labels of {clip.name}: frame {b['frame']} "
        f"(t={b['time_ns']}) is {_room(a['truth'])} in the golden, {_room(b['truth'])} in "
        f"the clip; {len(differ)} of {len(pairs)} frames differ (a relabelled clip: remake "
        "its golden with {update})",
        "update",
    )


def _room(name: str) -> str:
    return name or "unlabelled"


def compare(old: dict[str, Any], new: dict[str, Any]) -> list[Change]:
    """Every difference between two goldens (see the module docstring)."""
    changes: list[Change] = []
    if old.get("model_sha256") != new["model_sha256"]:
        changes.append(Change("model", old=old.get("model_sha256"), new=new["model_sha256"]))
    pinned = _replayed_settings(old)
    if pinned != new["settings"]:
        for key in sorted(set(pinned) | set(new["settings"])):
            a, b = pinned.get(key), new["settings"].get(key)
            if a != b:
                changes.append(Change("settings", stream=key, old=a, new=b))
    before, after = old.get("frames", []), new["frames"]
    if len(before) != len(after):
        changes.append(Change("frames", old=len(before), new=len(after)))
    for a, b in zip(before, after, strict=False):
        if a.get("truth") != b["truth"]:
            changes.append(
                Change("truth", b["frame"], b["time_ns"], "truth", a.get("truth"), b["truth"])
            )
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
