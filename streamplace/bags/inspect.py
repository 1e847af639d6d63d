"""``info`` of a robot's own recording: every topic with its type, count, rate and time
span, and which topics streamplace would read (:func:`~.frames.choose_topics`, or why it
cannot choose).

The summary is library data: where it names a setting (the image topic to give, the label
options) it names the *field*, as the package's errors do, and its text and JSON take how a
field is to be written (``name``; by default the field's own name). The command line writes
each as the flag of the command that reads a recording with it
(:func:`streamplace.console.flag`)."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from streamplace.bags.frames import Topics, choose_topics
from streamplace.bags.messages import TopicInfo
from streamplace.errors import StreamplaceError, UsageError


@dataclass(frozen=True)
class RecordingSummary:
    """What ``info`` says of a recording."""

    name: str
    kind: str  #: "ros" or "foxglove"
    topics: tuple[TopicInfo, ...]
    chosen: Topics | None  #: what streamplace would read (None: it cannot choose)
    cannot: UsageError | None = None  #: why it cannot choose (naming the field to give)

    def why_not(self, name: Callable[[str], str] = str) -> str | None:
        """Why streamplace cannot choose (None: it can), without the recording's name that
        starts the error; each field it names written as ``name(field)``."""
        if self.cannot is None:
            return None
        why = self.cannot.message.removeprefix(f"{self.name}: ")
        return _named(why, name, *self.cannot.fields)

    def to_json(self, name: Callable[[str], str] = str) -> str:
        """The summary as ``info --json`` prints it (``name``: as :meth:`why_not`)."""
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
            "cannot_choose": self.why_not(name),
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
            chosen = choose_topics(source.name, topics)
        except UsageError as exc:
            return RecordingSummary(source.name, source.kind, topics, None, exc)
        return RecordingSummary(source.name, source.kind, topics, chosen)


#: How a recording's labels are given, naming the fields of
#: :class:`~streamplace.bags.importer.ImportConfig` that give them.
_LABELS_HINT = "labels: give {labels} ROOMS.csv or {label_topic}"


def _named(text: str, name: Callable[[str], str], *fields: str) -> str:
    """``text`` with each ``{field}`` written as ``name(field)``, as an error's message is
    (:meth:`~streamplace.errors.StreamplaceError.named`, the one renderer)."""
    return StreamplaceError(text, *fields).named(name)


def format_recording(s: RecordingSummary, name: Callable[[str], str] = str) -> str:
    """The summary as ``info`` prints it (``name``: how a field it names is written, as
    :meth:`RecordingSummary.why_not`)."""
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
            + _named(_LABELS_HINT, name, "labels", "label_topic")
        )
    else:
        lines.append(f"would read: nothing yet: {s.why_not(name)}")
    return "\n".join(lines)
