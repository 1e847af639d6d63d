"""A robot's own ROS recording, opened with `rosbags <https://gitlab.com/ternaris/rosbags>`_
(pure Python, no ROS install): one or more ROS 1 ``.bag`` files, a rosbag2 folder
(``metadata.yaml`` with its numbered ``.mcap`` or ``.db3`` files) or a bare rosbag2 ``.mcap``
or ``.db3`` file.

rosbags was chosen over ``mcap-ros2-support`` because it reads all three containers (the
latter reads ROS 2 MCAP only), its writers make test recordings without ROS, and its
``AnyReader`` iterates chosen topics lazily in time order (flat memory).

:func:`.recording_checks.open_recording` checks the paths and opens them
(:class:`Recording`); its ``topics`` list every topic with its type, count and time span,
and :meth:`Recording.messages` yields
the messages of chosen topics, converted (:mod:`.ros_decode`), in log-time order. ROS 1 types
come back under their ROS 2 names (``sensor_msgs/msg/Image``). Every problem is one
:class:`~streamplace.errors.RecordingError` line naming the file (and topic and message).

Damage. rosbags reads no container past damage, and this module does not try to: a
damaged or cut-off file is refused as it is opened, naming the damaged file (inside a
rosbag2 folder too) and the tool that copies out what it holds (:mod:`.recording_checks`).
Damage met while reading (a chunk that fails its checksum) is refused too, naming how many
messages were read: a drive that silently lacks its end would train and score as a whole
one. A split rosbag2 recording is read only whole (:mod:`.recording_checks`). A rosbag2
folder's files are read one after another, so files that overlap in time would give log
times that run backwards: refused, naming the message.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from streamplace.bags.messages import BagMessage, TopicInfo
from streamplace.bags.ros_decode import KINDS, convert
from streamplace.errors import RecordingError


class ReaderOpenError(Exception):
    """rosbags would not open a recording (``cause``: its own error, as it raised it). Only
    the opening of the reader is wrapped, never streamplace's code around it, and it never
    leaves the package: :func:`.recording_checks.open_recording` says what ``cause`` means
    in a :class:`~streamplace.errors.RecordingError`."""

    def __init__(self, cause: Exception) -> None:
        super().__init__(cause)
        self.cause = cause


class Recording:
    """An open ROS recording (a context manager): its topics, and its messages on demand.
    :class:`ReaderOpenError` when rosbags cannot open it."""

    def __init__(
        self, paths: Sequence[Path], files: Sequence[Path], *, name: str | None = None
    ) -> None:
        from rosbags.highlevel import AnyReader

        self.paths = tuple(Path(p) for p in paths)
        self.kind = "ros"
        #: how messages name it: its path, the folder of its .bag files (``name``), or its
        #: first file and how many more
        self.name = recording_name(self.paths, name)
        #: the files it is read from (a rosbag2 folder's: those its metadata.yaml lists)
        self.files = tuple(Path(f) for f in files)
        #: How damage met while reading names the recording: its one file, when it has one.
        self._damage_name = str(files[0]) if len(files) == 1 else self.name
        #: What log times that run backwards mean (rosbags sorts each file's messages).
        self._why_backwards = (
            ": the folder's files, read one after another in the order its metadata.yaml "
            "lists them, overlap in time or are listed out of order"
            if len(files) > 1 and self.paths[0].is_dir()
            else ""
        )
        try:
            self._reader: Any = AnyReader(list(self.paths))
            self._reader.open()
        except Exception as exc:  # rosbags raises its own errors, and OSError, KeyError...
            raise ReaderOpenError(exc) from exc
        try:
            self.topics = self._topics()
        except BaseException:
            self._reader.close()
            raise

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._reader.close()

    @property
    def start_ns(self) -> int:
        """The log time of the recording's first message."""
        return int(self._reader.start_time)

    @property
    def end_ns(self) -> int:
        """The log time of the recording's last message (its start: none)."""
        return max(int(self._reader.end_time) - 1, self.start_ns)

    def _damaged(self, read: int, exc: BaseException) -> RecordingError:
        return RecordingError(
            f"{self._damage_name}: damaged after {read} readable messages "
            f"({first_line(exc)}): rosbags reads no further"
        )

    def _topics(self) -> tuple[TopicInfo, ...]:
        """Every topic with its type and count (its time span unknown: :meth:`spans`)."""
        return tuple(
            TopicInfo(
                name,
                str(info.msgtype),
                KINDS.get(str(info.msgtype)),
                int(info.msgcount),
                None,
                None,
            )
            for name, info in sorted(self._reader.topics.items())
        )

    def spans(self) -> tuple[TopicInfo, ...]:
        """:attr:`topics` with each one's first and last log time, by one pass over the
        recording's messages (no message is deserialized)."""
        first: dict[str, int] = {}
        last: dict[str, int] = {}
        read = 0
        try:
            for connection, t_ns, _ in self._reader.messages():
                topic, t = connection.topic, int(t_ns)
                first[topic] = min(first.get(topic, t), t)
                last[topic] = max(last.get(topic, t), t)
                read += 1
        except Exception as exc:
            raise self._damaged(read, exc) from None
        return tuple(
            t._replace(first_ns=first.get(t.name), last_ns=last.get(t.name)) for t in self.topics
        )

    def messages(self, topics: Sequence[str]) -> Iterator[BagMessage]:
        """The messages on ``topics``, converted (:mod:`.messages`), in log-time order."""
        wanted = set(topics)
        connections = [c for c in self._reader.connections if c.topic in wanted]
        counts: dict[str, int] = {}
        raw_messages = self._reader.messages(connections=connections)
        read = 0
        previous: int | None = None
        while True:
            try:
                connection, t_ns, raw = next(raw_messages)
            except StopIteration:
                return
            except Exception as exc:  # a damaged chunk or page
                raise self._damaged(read, exc) from None
            read += 1
            topic = connection.topic
            index = counts[topic] = counts.get(topic, -1) + 1
            t_ns = int(t_ns)
            if previous is not None and t_ns < previous:
                where = f"{self.name}: {topic} message {index}"
                raise RecordingError(
                    f"{where}: its log time runs backwards, "
                    f"{(previous - t_ns) / 1e9:.3f} s before the message read before it"
                    + self._why_backwards
                )
            previous = t_ns
            try:
                msg = self._reader.deserialize(raw, connection.msgtype)
                value = convert(msg, connection.msgtype)
            except RecordingError as exc:
                raise RecordingError(f"{self.name}: {topic} message {index}: {exc}") from None
            except Exception as exc:
                raise RecordingError(
                    f"{self.name}: {topic} message {index}: does not decode as "
                    f"{connection.msgtype} ({first_line(exc)})"
                ) from None
            if value is not None:
                yield BagMessage(topic, t_ns, value)


def first_line(exc: BaseException) -> str:
    """The first line of an error of rosbags (its own words), or its type."""
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def recording_name(paths: Sequence[Path], name: str | None = None) -> str:
    """How messages name a recording: ``name`` (the folder of its .bag files), its path, or
    its first file and how many more."""
    return name or (str(paths[0]) if len(paths) == 1 else f"{paths[0]} (+{len(paths) - 1})")
