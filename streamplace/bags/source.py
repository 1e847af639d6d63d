"""One interface over the recordings streamplace reads besides its own logs: a ROS
recording (:mod:`.recording`, through rosbags) or a Foxglove MCAP of another tool
(:mod:`.foxglove`). :func:`~.kinds.recording_kind` tells them from a streamplace log, and
:func:`open_source` opens either as a :class:`Source`."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from streamplace.bags.messages import BagMessage, TopicInfo
from streamplace.errors import RecordingError


class Source(Protocol):
    """A recording open for reading."""

    name: str  #: how errors name it
    kind: str  #: "ros" or "foxglove"

    @property
    def topics(self) -> tuple[TopicInfo, ...]: ...

    @property
    def start_ns(self) -> int: ...

    @property
    def end_ns(self) -> int:
        """The log time of its last message (with none, its start)."""
        ...

    def spans(self) -> tuple[TopicInfo, ...]: ...

    def messages(self, topics: Sequence[str]) -> Iterator[BagMessage]: ...


@dataclass
class _Foxglove:
    """A Foxglove MCAP as a :class:`Source`."""

    path: Path
    kind: str = "foxglove"

    def __post_init__(self) -> None:
        from streamplace.bags.foxglove import foxglove_topics

        self.name = str(self.path)
        self._topics = foxglove_topics(self.path)

    @property
    def topics(self) -> tuple[TopicInfo, ...]:
        return self._topics

    @property
    def start_ns(self) -> int:
        firsts = [t.first_ns for t in self._topics if t.first_ns is not None]
        return min(firsts) if firsts else 0

    @property
    def end_ns(self) -> int:
        lasts = [t.last_ns for t in self._topics if t.last_ns is not None]
        return max(lasts) if lasts else self.start_ns

    def spans(self) -> tuple[TopicInfo, ...]:
        return self._topics

    def messages(self, topics: Sequence[str]) -> Iterator[BagMessage]:
        from streamplace.bags.foxglove import foxglove_messages

        return foxglove_messages(self.path, topics)


def source_kind(paths: Sequence[Path], *, cold: bool = False) -> str:
    """What :func:`open_source` reads ``paths`` as, when :func:`~.kinds.recording_kind` has
    not said: ``"foxglove"`` (one MCAP of Foxglove messages) or ``"ros"``;
    :class:`RecordingError` for a path that is neither (``cold``: the command reads COLD
    sequence folders too, ``pack``, so a folder that is neither says what each needs)."""
    from streamplace.bags.foxglove import is_foxglove_mcap
    from streamplace.bags.kinds import is_ros_recording
    from streamplace.bags.recording_checks import not_a_recording_folder

    paths = [Path(p) for p in paths]
    if len(paths) == 1 and paths[0].suffix == ".mcap" and is_foxglove_mcap(paths[0]):
        return "foxglove"
    bad = next((p for p in paths if p.exists() and not is_ros_recording(p)), None)
    if bad is not None and bad.is_dir():
        raise RecordingError(not_a_recording_folder(bad, cold=cold))
    if bad is not None:
        raise RecordingError(
            f"{bad}: not a recording streamplace reads (a ROS 1 .bag, a rosbag2 folder or "
            ".mcap/.db3, or an MCAP of Foxglove image messages)"
        )
    return "ros"


@contextmanager
def open_source(paths: Sequence[Path], kind: str, *, cold: bool = False) -> Iterator[Source]:
    """Open a recording for reading as what ``kind`` says it is (:func:`~.kinds.recording_kind`
    or :func:`source_kind`): a Foxglove MCAP, or a ROS recording (a ``"folder"`` that is
    neither is refused by :func:`~.recording_checks.open_recording`, saying what a folder
    needs; ``cold``: what each kind of folder needs)."""
    from streamplace.bags.recording_checks import open_recording

    paths = [Path(p) for p in paths]
    if kind == "foxglove":
        yield _Foxglove(paths[0])
        return
    with open_recording(paths, cold=cold) as recording:
        yield recording
