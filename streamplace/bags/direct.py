"""A recording read directly, as the log ``pack`` would write from it, without writing it.

``replay`` and ``train`` read a robot's own recording through :class:`RecordingLog`. Its
frames are, by construction, those that reading back the log ``pack`` writes gives: the
same join (:mod:`.frames`), the same records (:func:`.importer.read_recording`), encoded as
the log's messages (:func:`streamplace.logs.stream_messages`, what the log writer writes)
with its sequence's record (:func:`streamplace.logs.stream_metadata`) and read back by the
log's own reader (:func:`streamplace.logs.decode_frames`), in memory.
So a model trained on a recording is the one trained on its packed log, byte for byte, and
a replay of it gives its packed log's figures.

One difference: ``pack`` decodes each frame's JPEG to refuse a damaged one before it
writes it; read directly, a frame is left to its reader, as a frame of a log is (a replay
skips a damaged frame with a warning and refuses one under 32x24, ``train`` refuses
either, naming it).

A recording is opened when a :class:`RecordingLog` is made (its topics and span, the topics
chosen and the labels checked against them, so that a bad ``--image-topic`` or
``ROOMS.csv`` is refused before any frame of any input is read), and stays open until its
frames are first read (:meth:`RecordingLog.close`, or its context, closes it unread).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import ExitStack
from pathlib import Path

from streamplace.bags.frames import Topics, join_notes
from streamplace.bags.importer import ImportConfig, drive_part, read_recording
from streamplace.bags.intervals import RoomInterval
from streamplace.bags.rooms import read_rooms
from streamplace.bags.source import Source, open_source
from streamplace.cold import PlaceLabel
from streamplace.logs import LogFrame, decode_frames, stream_messages, stream_metadata


class RecordingLog:
    """A robot's own recording (``paths``: one recording) read as a streamplace log;
    ``kind``: what :func:`~streamplace.bags.kinds.recording_kind` (or, for paths given as
    a recording, :func:`~streamplace.bags.source.source_kind`) found it to be."""

    def __init__(
        self, paths: Sequence[Path], config: ImportConfig | None = None, *, kind: str
    ) -> None:
        self.paths = tuple(Path(p) for p in paths)
        self._kind = kind
        self.config = config = config or ImportConfig()
        self._rooms: tuple[RoomInterval, ...] | None = (
            read_rooms(config.labels) if config.labels is not None else None
        )
        self._open: ExitStack | None = ExitStack()
        try:
            source = self._open.enter_context(open_source(self.paths, self._kind))
            self.name = source.name  #: how messages name it
            self.kind = source.kind  #: "ros" or "foxglove"
            self.start_ns = source.start_ns  #: its first message's log time
            self.topics: Topics = config.topics_of(source)
            self.part = drive_part(source, self.topics, self._rooms)  #: its labels' COLD part
            self._images = next(
                (t.messages for t in source.topics if t.name == self.topics.image), None
            )
        except BaseException:
            self.close()
            raise
        self._source: Source | None = source
        #: What reading its frames met that a user is told (:func:`.frames.join_notes`),
        #: filled in once they are read.
        self.notes: list[str] = []

    @property
    def frames_stated(self) -> int | None:
        """How many frames it holds: its image topic's messages (None when a window or a
        frame limit is given, or the recording does not say)."""
        c = self.config
        if c.start is not None or c.end is not None or c.max_frames is not None:
            return None
        return self._images

    def label_rooms(self) -> set[str] | None:
        """The rooms its ``ROOMS.csv`` names (None: labels from a topic, or none)."""
        if self._rooms is None:
            return None
        rooms = set()
        for interval in self._rooms:
            try:
                rooms.add(PlaceLabel.parse(interval.room).room)
            except ValueError:
                continue  # read unlabelled, and said
        return rooms

    def frames(self) -> Iterator[LogFrame]:
        """Its frames, lazily, in time order: those of its packed log (module docstring).
        The first reading uses the recording as it was opened (opening a recording is not
        free: rosbags reads its metadata and builds its types' readers), and closes it."""
        with ExitStack() as stack:
            if self._open is not None and self._source is not None:
                source = self._source
                stack.push(self._open.pop_all())
                self._open = self._source = None
            else:
                source = stack.enter_context(open_source(self.paths, self._kind))
            read = read_recording(
                source, self.paths, self.config, self._rooms, checked=False, part=self.part
            )
            messages = stream_messages(read.meta, read.records)
            yield from decode_frames(Path(self.name), messages, stream_metadata(read.meta))
            self.notes = join_notes(read.window.kept)

    def close(self) -> None:
        """Close the recording if it is still open (it is until its frames are read)."""
        if self._open is not None:
            self._open.close()
            self._open = self._source = None

    def __enter__(self) -> RecordingLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
