"""A robot's own ROS recording, opened with `rosbags <https://gitlab.com/ternaris/rosbags>`_
(pure Python, no ROS install): one or more ROS 1 ``.bag`` files, a rosbag2 folder
(``metadata.yaml`` with its numbered ``.mcap`` or ``.db3`` files) or a bare rosbag2 ``.mcap``
or ``.db3`` file.

rosbags was chosen over ``mcap-ros2-support`` because it reads all three containers (the
latter reads ROS 2 MCAP only), its writers make test recordings without ROS, and its
``AnyReader`` iterates chosen topics lazily in time order (flat memory).

:func:`open_recording` checks the paths and opens them (:class:`Recording`); its ``topics``
list every topic with its type, count and time span, and :meth:`Recording.messages` yields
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

# re-exported: this module was their home, and callers import them from it
from streamplace.bags.recording_checks import STORAGE_SUFFIXES as STORAGE_SUFFIXES
from streamplace.bags.recording_checks import _check_split, _unreadable, _why
from streamplace.bags.recording_checks import describe_damage as describe_damage
from streamplace.bags.recording_checks import listed_files as listed_files
from streamplace.bags.recording_checks import not_a_recording_folder as not_a_recording_folder
from streamplace.bags.ros_decode import KINDS, convert
from streamplace.errors import RecordingError


def is_ros_recording(path: Path) -> bool:
    """Whether ``path`` looks like a ROS recording: a ``.bag`` or ``.db3`` file, a folder
    holding ``metadata.yaml``, a folder of ROS 1 ``.bag`` files (:func:`ros1_files`), or an
    ``.mcap`` whose profile is ``ros2``."""
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").is_file() or bool(ros1_files(path))
    if path.suffix in (".bag", ".db3"):
        return True
    return path.suffix == ".mcap" and _mcap_profile(path) == "ros2"


def _mcap_profile(path: Path) -> str | None:
    """The profile an MCAP file's header states (None: not an MCAP, or unreadable)."""
    if not path.is_file():  # a pipe or a device: never opened here (it could block)
        return None
    try:
        with path.open("rb") as f:
            head = f.read(8 + 9 + 4 + 256)
    except OSError:
        return None
    if not head.startswith(b"\x89MCAP0\r\n") or len(head) < 8 + 9 + 4 or head[8] != 0x01:
        return None
    size = int.from_bytes(head[17:21], "little")
    return head[21 : 21 + size].decode("utf-8", "replace")


class Recording:
    """An open ROS recording (a context manager): its topics, and its messages on demand."""

    def __init__(self, paths: Sequence[Path], *, name: str | None = None) -> None:
        from rosbags.highlevel import AnyReader

        self.paths = tuple(Path(p) for p in paths)
        self.kind = "ros"
        #: how messages name it: its path, the folder of its .bag files (``name``), or its
        #: first file and how many more
        self.name = name or (
            str(self.paths[0])
            if len(self.paths) == 1
            else f"{self.paths[0]} (+{len(self.paths) - 1})"
        )
        files = self._files()
        #: How damage met while reading names the recording: its one file, when it has one.
        self._damage_name = str(files[0]) if len(files) == 1 else self.name
        #: What log times that run backwards mean (rosbags sorts each file's messages).
        self._why_backwards = (
            ": the folder's files, read one after another in the order its metadata.yaml "
            "lists them, overlap in time or are listed out of order"
            if len(files) > 1 and self.paths[0].is_dir()
            else ""
        )
        self._reader: Any = AnyReader(list(self.paths))
        try:
            self._reader.open()
        except Exception as exc:  # rosbags raises its own errors, and OSError, KeyError...
            raise RecordingError(self._open_problem(files, exc)) from None
        self.topics = self._topics()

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

    def _files(self) -> list[Path]:
        """The files the recording is read from: a rosbag2 folder's storage files (those
        its metadata.yaml lists; none when it cannot be read here), or the paths."""
        if len(self.paths) == 1 and self.paths[0].is_dir():
            return listed_files(self.paths[0]) or []
        return list(self.paths)

    def _open_problem(self, files: Sequence[Path], exc: BaseException) -> str:
        """One line on why rosbags cannot open the recording: naming the file that is
        damaged, found by opening each on its own when there are several (or a folder)."""
        if len(files) > 1 or self.paths[0].is_dir():
            found = _unreadable(files)
            if found is not None:
                path, cause = found
                return f"{path}: {describe_damage(path, cause)}"
            return f"{self.name}: not a readable ROS recording ({_why(exc)})"  # its metadata
        return f"{self.name}: {describe_damage(self.paths[0], exc)}"

    def _damaged(self, read: int, exc: BaseException) -> RecordingError:
        return RecordingError(
            f"{self._damage_name}: damaged after {read} readable messages "
            f"({_why(exc)}): rosbags reads no further"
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
                    f"{connection.msgtype} ({_why(exc)})"
                ) from None
            if value is not None:
                yield BagMessage(topic, t_ns, value)


def ros1_files(folder: Path) -> list[Path]:
    """The ROS 1 ``.bag`` files a folder without ``metadata.yaml`` holds, in name order:
    one drive recorded in several files (``rosbag record --split``), read as one recording
    (rosbags merges their messages in time order, so the order of the names does not
    matter). Empty when it holds none, or has a ``metadata.yaml`` (a rosbag2 folder)."""
    if (folder / "metadata.yaml").is_file():
        return []
    try:
        return sorted(p for p in folder.iterdir() if p.suffix == ".bag" and p.is_file())
    except OSError:
        return []


def open_recording(paths: Sequence[Path], *, cold: bool = False) -> Recording:
    """Open a ROS recording: one rosbag2 folder or bare ``.mcap``/``.db3``, or one or more
    ROS 1 ``.bag`` files. :class:`RecordingError` for a path that is missing, a folder
    without ``metadata.yaml`` (``cold``: see :func:`not_a_recording_folder`), a split
    rosbag2 recording that lacks one of its files, a mix of kinds, or a recording rosbags
    cannot read."""
    paths = [Path(p) for p in paths]
    name = None
    if len(paths) == 1 and paths[0].is_dir() and ros1_files(paths[0]):
        name, paths = str(paths[0]), ros1_files(paths[0])  # a drive split into .bag files
    for path in paths:
        if not path.exists():
            raise RecordingError(f"{path}: no such file or folder")
        if path.is_dir() and not (path / "metadata.yaml").is_file():
            raise RecordingError(not_a_recording_folder(path, cold=cold))
    if len(paths) > 1 and not all(p.suffix == ".bag" for p in paths):
        raise RecordingError(
            f"{paths[1]}: several recordings are read together only as ROS 1 .bag files; "
            "give one rosbag2 folder or file at a time"
        )
    if paths[0].is_dir():
        _check_split(paths[0])
    return Recording(paths, name=name)
