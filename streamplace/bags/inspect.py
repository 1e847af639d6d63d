"""``info`` of a robot's own recording: every topic with its type, count, rate and time
span, and which topics streamplace would read (:func:`~.frames.choose_topics`, or why it
cannot choose)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from streamplace.bags.frames import Topics, choose_topics
from streamplace.bags.messages import TopicInfo
from streamplace.errors import UsageError


@dataclass(frozen=True)
class RecordingSummary:
    """What ``info`` says of a recording."""

    name: str
    kind: str  #: "ros" or "foxglove"
    topics: tuple[TopicInfo, ...]
    chosen: Topics | None  #: what streamplace would read (None: it cannot choose)
    why_not: str | None  #: why it cannot choose

    def to_json(self) -> str:
        doc = {
            "recording": self.name,
            "kind": self.kind,
            "topics": [{**t._asdict(), "rate_hz": rate(t)} for t in self.topics],
            "would_read": None
            if self.chosen is None
            else {
                "image": self.chosen.image,
                "pose": self.chosen.pose,
                "odom": self.chosen.odom,
            },
            "cannot_choose": self.why_not,
        }
        return json.dumps(doc, indent=2, sort_keys=True)


def rate(topic: TopicInfo) -> float | None:
    """Messages a second over the topic's span (None: fewer than two messages)."""
    if topic.messages < 2 or topic.first_ns is None or topic.last_ns is None:
        return None
    span = (topic.last_ns - topic.first_ns) / 1e9
    return None if span <= 0 else (topic.messages - 1) / span


def inspect_recording(paths: Sequence[Path]) -> RecordingSummary:
    """The summary of the recording ``paths`` (one pass over its messages, none decoded)."""
    from streamplace.bags.source import open_source, source_kind

    with open_source(paths, source_kind(paths)) as source:
        topics = source.spans()
        try:
            chosen: Topics | None = choose_topics(source.name, topics)
            why = None
        except UsageError as exc:
            chosen, why = None, str(exc).split(": ", 1)[-1]
        return RecordingSummary(source.name, source.kind, topics, chosen, why)


def format_recording(s: RecordingSummary) -> str:
    """The summary as ``info`` prints it."""
    width = max((len(t.name) for t in s.topics), default=5)
    types = max((len(t.msgtype) for t in s.topics), default=4)
    lines = [f"recording: {s.name} ({s.kind})", "topics:"]
    firsts = [t.first_ns for t in s.topics if t.first_ns is not None]
    t0 = min(firsts) if firsts else 0
    for t in s.topics:
        r = rate(t)
        span = (
            ""
            if t.first_ns is None or t.last_ns is None
            else f"  {(t.first_ns - t0) / 1e9:7.1f} s to {(t.last_ns - t0) / 1e9:7.1f} s"
        )
        shown = f"{r:6.2f}/s" if r is not None else "      - "
        lines.append(
            f"  {t.name:<{width}}  {t.msgtype:<{types}}  {t.messages:6d} msgs  {shown}{span}"
        )
    if s.chosen is not None:
        c = s.chosen
        lines.append(
            f"would read: images {c.image}; pose {c.pose or 'none'}; odometry {c.odom or 'none'}; "
            "labels: give --labels ROOMS.csv or --label-topic"
        )
    else:
        lines.append(f"would read: nothing yet: {s.why_not}")
    return "\n".join(lines)
