"""One interface over the recordings streamplace reads besides its own logs: a ROS
recording (:mod:`.recording`, through rosbags) or a Foxglove MCAP of another tool
(:mod:`.foxglove`). :func:`is_recording` tells them from a streamplace log, and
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

    def spans(self) -> tuple[TopicInfo, ...]: ...

    def messages(self, topics: Sequence[str]) -> Iterator[BagMessage]: ...


def is_recording(path: Path) -> bool:
    """Whether ``path`` is a recording of another tool (ROS, or a Foxglove MCAP that is not
    a streamplace log)."""
    from streamplace.bags.foxglove import is_foxglove_mcap
    from streamplace.bags.recording import is_ros_recording

    path = Path(path)
    return is_ros_recording(path) or (path.suffix == ".mcap" and is_foxglove_mcap(path))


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

    def spans(self) -> tuple[TopicInfo, ...]:
        return self._topics

    def messages(self, topics: Sequence[str]) -> Iterator[BagMessage]:
        from streamplace.bags.foxglove import foxglove_messages

        return foxglove_messages(self.path, topics)


@contextmanager
def open_source(paths: Sequence[Path]) -> Iterator[Source]:
    """Open a recording (ROS or Foxglove MCAP) for reading; :class:`RecordingError` for one
    that is neither."""
    from streamplace.bags.foxglove import is_foxglove_mcap
    from streamplace.bags.recording import is_ros_recording, open_recording

    paths = [Path(p) for p in paths]
    if len(paths) == 1 and paths[0].suffix == ".mcap" and is_foxglove_mcap(paths[0]):
        yield _Foxglove(paths[0])
        return
    if not all(is_ros_recording(p) or not p.exists() for p in paths):
        bad = next(p for p in paths if p.exists() and not is_ros_recording(p))
        raise RecordingError(
            f"{bad}: not a recording streamplace reads (a ROS 1 .bag, a rosbag2 folder or "
            ".mcap/.db3, or an MCAP of Foxglove image messages)"
        )
    with open_recording(paths) as recording:
        yield recording
