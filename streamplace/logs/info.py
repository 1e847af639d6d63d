"""Summaries of MCAP logs: topics, counts, timing, gaps, labels and metadata."""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from streamplace.errors import RecordingError
from streamplace.logs import (
    FRAME_TOPICS,
    IMAGE_TOPIC,
    LABEL_TOPIC,
    POSE_TOPIC,
    RawMessage,
    Recovery,
    decode_label,
    iter_raw,
    read_metadata,
)

#: An interval counts as a gap when it exceeds both this many seconds and
#: ``GAP_FACTOR`` times the median frame interval.
GAP_SECONDS = 1.0
GAP_FACTOR = 5.0


@dataclass(frozen=True)
class TopicSummary:
    topic: str
    schema: str
    messages: int


@dataclass(frozen=True)
class Gap:
    after_frame: int  #: index of the frame before the gap
    start_ns: int  #: log time of that frame
    seconds: float  #: length of the gap


@dataclass(frozen=True)
class LogSummary:
    path: str
    bytes: int
    complete: bool  #: False when read with --recover from a damaged file
    stopped: str | None  #: why a recovery stopped reading, None otherwise
    topics: list[TopicSummary]
    frames: int
    start_ns: int | None
    end_ns: int | None
    duration_s: float
    frame_rate_hz: float | None  #: 1 / median frame interval
    gaps: list[Gap]
    labels: dict[str, int]
    metadata: list[dict[str, object]] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  #: damaged chunks a recovery passed over
    partial_frames: int = 0  #: frames a recovery found only some of the messages of

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2)


def summarize(path: Path, *, recover: bool = False) -> LogSummary:
    """Summarize a complete log; with ``recover``, when the log is truncated or damaged,
    summarize whatever its complete, intact chunks still hold instead of failing."""
    path = Path(path)
    try:
        summary = _summarize(path, iter_raw(path), complete=True)
        metadata: list[dict[str, object]] = [
            {"name": name, "data": data} for name, data in read_metadata(path)
        ]
        return replace(summary, metadata=metadata)
    except RecordingError:
        if not recover:
            raise
    recovery = Recovery(path)
    summary = _summarize(path, recovery.messages(), complete=False)
    return replace(summary, stopped=recovery.stopped, skipped=recovery.skipped)


def _summarize(path: Path, messages: Iterable[RawMessage], *, complete: bool) -> LogSummary:
    """Counts, times and labels. A frame counts when its image and pose were read, and, in a
    recovery from a labelled log, its label too: a recovery may find only part of a frame."""
    counts: Counter[tuple[str, str]] = Counter()
    # A frame is the messages of one sequence number at one log time, as the reader joins
    # them (a log made elsewhere may number every message 0: its frames are still its own).
    # Per frame only its topics and label bytes are kept (its time is its key), no image bytes.
    parts: dict[tuple[int, int], set[str]] = {}
    label_data: dict[tuple[int, int], bytes] = {}
    for msg in messages:
        counts[(msg.topic, msg.schema)] += 1
        if msg.topic in FRAME_TOPICS:
            key = (msg.sequence, msg.log_time_ns)
            parts.setdefault(key, set()).add(msg.topic)
            if msg.topic == LABEL_TOPIC:
                label_data[key] = msg.data
    # A complete log may hold unlabelled frames; in a recovered one, a labelled log's frame
    # without its label most likely lost it with a damaged chunk.
    labelled = not complete and any(topic == LABEL_TOPIC for topic, _ in counts)
    needed = {IMAGE_TOPIC, POSE_TOPIC} | ({LABEL_TOPIC} if labelled else set())
    labels: Counter[str] = Counter()
    times: list[int] = []
    partial = 0
    for key, topics in parts.items():
        if not needed <= topics:
            partial += 1
            continue
        times.append(key[1])  # the frame's log time
        if LABEL_TOPIC in topics:
            try:
                labels[decode_label(label_data[key])[0].text] += 1
            except (ValueError, KeyError, TypeError, RecursionError):
                raise RecordingError(
                    f"{path}: label message {key[0]} on {LABEL_TOPIC} does not decode"
                ) from None
    stamps = np.sort(np.asarray(times, dtype=np.int64))
    gaps: list[Gap] = []
    rate: float | None = None
    if stamps.size >= 2:
        dt = np.diff(stamps) / 1e9
        median = float(np.median(dt))
        rate = 1.0 / median if median > 0 else None
        threshold = max(GAP_SECONDS, GAP_FACTOR * median)
        gaps = [Gap(int(i), int(stamps[i]), float(dt[i])) for i in np.flatnonzero(dt > threshold)]
    return LogSummary(
        path=str(path),
        bytes=path.stat().st_size,
        complete=complete,
        stopped=None,
        topics=[TopicSummary(t, s, n) for (t, s), n in sorted(counts.items())],
        frames=int(stamps.size),
        start_ns=int(stamps[0]) if stamps.size else None,
        end_ns=int(stamps[-1]) if stamps.size else None,
        duration_s=float(stamps[-1] - stamps[0]) / 1e9 if stamps.size else 0.0,
        frame_rate_hz=rate,
        gaps=gaps,
        labels=dict(sorted(labels.items())),
        partial_frames=partial,
    )


def format_summary(s: LogSummary) -> str:
    """The human-readable form of ``streamplace info``."""
    lines = [f"log:       {s.path} ({s.bytes / 1e6:.1f} MB)"]
    if not s.complete:
        lines.append(
            f"recovered: {s.frames} frames from complete chunks; "
            f"reading stopped: {s.stopped or 'at the end of the file'}"
        )
        if s.skipped:
            lines.append(f"skipped:   {len(s.skipped)} damaged part(s): {'; '.join(s.skipped)}")
        if s.partial_frames:
            lines.append(f"partial:   {s.partial_frames} frame(s) with messages lost, not counted")
    lines.append(f"frames:    {s.frames}")
    lines.append(f"duration:  {s.duration_s:.1f} s")
    if s.frame_rate_hz is not None:
        lines.append(f"rate:      {s.frame_rate_hz:.2f} frames/s (median interval)")
    lines.append("topics:")
    for t in s.topics:
        lines.append(f"  {t.topic:<16} {t.schema:<28} {t.messages:>7} msgs")
    lines.append(
        f"gaps:      {len(s.gaps)}" + (" (> max(1 s, 5x median interval))" if s.gaps else "")
    )
    for g in s.gaps:
        lines.append(f"  after frame {g.after_frame}: {g.seconds:.1f} s")
    lines.append("labels:")
    for label, n in s.labels.items():
        lines.append(f"  {label:<10} {n:>7}")
    for m in s.metadata:
        lines.append(f"metadata {m['name']}:")
        data = m["data"]
        assert isinstance(data, dict)
        for k, v in data.items():
            lines.append(f"  {k}: {v}")
    return "\n".join(lines)
