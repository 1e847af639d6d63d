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

    @property
    def end_ns(self) -> int:
        """The log time of its last message (with none, its start)."""
        ...

    def spans(self) -> tuple[TopicInfo, ...]: ...

    def messages(self, topics: Sequence[str]) -> Iterator[BagMessage]: ...


def recording_kind(path: Path) -> str | None:
    """How ``path`` is read, found once: ``"ros"`` (a ROS recording), ``"foxglove"`` (a
    Foxglove MCAP that is not a streamplace log), ``"folder"`` (a folder that is neither a
    rosbag2 folder nor shaped as a COLD sequence, :func:`looks_like_cold`: read as a
    recording, so that :func:`open_source` refuses it saying what a rosbag2 folder needs,
    and ``pack`` what each kind of folder needs, not only what COLD's needs), or None (a
    streamplace log, a COLD sequence folder). Give it to :func:`open_source` as ``kind``."""
    from streamplace.bags.foxglove import is_foxglove_mcap
    from streamplace.bags.recording import is_ros_recording

    path = Path(path)
    if is_ros_recording(path):
        return "ros"
    if path.is_dir():
        return None if looks_like_cold(path) else "folder"
    return "foxglove" if path.suffix == ".mcap" and is_foxglove_mcap(path) else None


def is_recording(path: Path) -> bool:
    """Whether ``path`` is to be read as a recording of another tool (ROS, or a Foxglove
    MCAP that is not a streamplace log), not as a COLD sequence folder or a streamplace
    log (:func:`recording_kind`)."""
    return recording_kind(path) is not None


def looks_like_cold(folder: Path) -> bool:
    """Whether ``folder`` is shaped as a COLD sequence folder, rightly or not: named
    ``seq<N>_<cond><K>``, or holding ``localization/`` or ``std_cam/`` (COLD's reader then
    says precisely what it lacks)."""
    from streamplace.cold.names import SEQUENCE_RE

    folder = Path(folder)
    return (
        SEQUENCE_RE.match(folder.resolve().name) is not None
        or (folder / "localization").is_dir()
        or (folder / "std_cam").is_dir()
    )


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


@contextmanager
def open_source(
    paths: Sequence[Path], *, cold: bool = False, kind: str | None = None
) -> Iterator[Source]:
    """Open a recording (ROS or Foxglove MCAP) for reading; :class:`RecordingError` for one
    that is neither. ``cold``: the command reads COLD sequence folders too (``pack``), so a
    folder that is neither says what each kind of folder needs. ``kind``: what
    :func:`recording_kind` found the one path to be, so it is not found again."""
    from streamplace.bags.foxglove import is_foxglove_mcap
    from streamplace.bags.recording import (
        is_ros_recording,
        not_a_recording_folder,
        open_recording,
    )

    paths = [Path(p) for p in paths]
    if kind is not None and len(paths) == 1:
        if kind == "foxglove":
            yield _Foxglove(paths[0])
        else:  # "ros", or "folder": refused by open_recording, saying what a folder needs
            with open_recording(paths, cold=cold) as recording:
                yield recording
        return
    if len(paths) == 1 and paths[0].suffix == ".mcap" and is_foxglove_mcap(paths[0]):
        yield _Foxglove(paths[0])
        return
    if not all(is_ros_recording(p) or not p.exists() for p in paths):
        bad = next(p for p in paths if p.exists() and not is_ros_recording(p))
        if bad.is_dir():
            raise RecordingError(not_a_recording_folder(bad, cold=cold))
        raise RecordingError(
            f"{bad}: not a recording streamplace reads (a ROS 1 .bag, a rosbag2 folder or "
            ".mcap/.db3, or an MCAP of Foxglove image messages)"
        )
    with open_recording(paths, cold=cold) as recording:
        yield recording
