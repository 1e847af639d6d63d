"""What a replay accepts as input, checked before or while its frames are read.

- **Each log once.** The same file given twice (by another spelling, a symlink or a hard
  link) is refused before any frame: its frames would be counted twice in every figure.
- **Logs it can read.** A log whose ``streamplace.log`` record states a format version
  newer than :data:`~streamplace.logs.FORMAT_VERSION` is refused, naming the file's
  version and the newest this streamplace reads; a results log (``replay -o``) given as
  a recording is refused as a results log.
- **Time order, as pack keeps it.** Frames are replayed in time order, and a log's frame
  numbers (the MCAP ``sequence`` of its image messages) must run in the same order: a
  frame whose time runs backwards, or two frames of one time out of frame order, is
  refused in one line naming the log, both frames and their times. Refused rather than
  re-sorted with the filter reset: ``pack`` refuses such times in COLD's label files
  (``cold.iter_places``), so no log it wrote holds them; one that does was made or edited
  by something else, and neither order can be trusted to be the drive's (the filter's
  transition over a negative gap, thesis eq. 2.7, has no meaning).
- **Labels against the model's rooms.** Every frame's label is checked, not only the log's
  label set: a room the model does not know is said once per log and room (the first frame
  that has it), and its frames count as wrong in every stream (the classifier cannot name
  it; :mod:`.summary`). Counted rather than refused, because a test drive through a room
  left out of training is an honest test of the rejection (thesis §5.5).
- **Frames that decode.** A log of which fewer than :data:`MIN_DECODED_SHARE` of the frames
  replayed decode (corrupt JPEG payloads) is refused once its frames are read: the filter
  would run on prediction alone, and its figures would measure the room prior, not the
  classifier. Above that share, each skipped frame is a warning line and counts as wrong.
- **Camera frames.** A frame smaller than the 32x24 tiny image (:mod:`streamplace.jpeg`)
  is refused, naming the log and frame, as ``train`` and ``pack`` refuse it: its tiny image
  would be pixels the camera never saw, and the figures would measure nothing.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Protocol

from streamplace.atomic import same_file
from streamplace.cold import PlaceLabel
from streamplace.errors import RecordingError, StreamplaceError, UsageError
from streamplace.logs import (
    FORMAT_VERSION,
    IMAGE_TOPIC,
    LABEL_TOPIC,
    LOG_METADATA,
    RawMessage,
    decode_label,
    is_results_log,
    iter_raw,
    label_set_stated,
)
from streamplace.replay.frames import Metadata

#: A log of which fewer of the frames replayed decode is refused ("almost no frame").
MIN_DECODED_SHARE = 0.1


def check_distinct(logs: Sequence[Path]) -> None:
    """Refuse a log given twice, however it is spelled."""
    for j, later in enumerate(logs):
        for earlier in logs[:j]:
            if same_file(Path(earlier), Path(later)):
                raise UsageError(
                    f"{later}: the same log as {earlier}, given twice "
                    "(a replay reads each log once)"
                )


def check_format(path: Path, metadata: Metadata) -> None:
    """Refuse a results log given as a recording, and a log of a newer format version."""
    records = dict(metadata)
    if is_results_log(metadata):
        raise RecordingError(
            f"{path}: a results log (replay -o), not a recording; "
            "replay and check read the logs that pack writes, view reads results logs"
        )
    check_version(path, records.get(LOG_METADATA, {}).get("format_version"), "log", FORMAT_VERSION)


def check_version(path: Path, text: str | None, what: str, newest: int) -> None:
    """A :class:`RecordingError` unless ``text``, the ``what`` format version ``path``
    states (None: it states none, as the first files did), is a number from 1 to
    ``newest``; the message gives the file's own version."""
    if text is None:
        return
    try:
        version = int(text)
    except ValueError:
        raise RecordingError(f"{path}: {what} format version {text!r} is not a number") from None
    if version > newest:
        raise RecordingError(
            f"{path}: {what} format version {version} is newer than this streamplace reads "
            f"(up to {newest}); upgrade streamplace"
        )
    if version < 1:
        raise RecordingError(f"{path}: {what} format version {version} is not a valid version")


def in_order(path: Path, messages: Iterator[RawMessage]) -> Iterator[RawMessage]:
    """``messages``, refusing image messages whose frame numbers and times disagree (see the
    module docstring). Read in time order, a frame whose time runs backwards shows as a
    frame number lower than one already read; read in file order (a damaged index), as a
    time lower than the previous one."""
    top_seq = -1  # the highest frame number read so far, and its time
    top_ns = 0
    last_ns: int | None = None
    for msg in messages:
        if msg.topic == IMAGE_TOPIC:
            if msg.sequence == top_seq:
                raise RecordingError(f"{path}: frame {msg.sequence} appears twice")
            if msg.sequence < top_seq or (last_ns is not None and msg.log_time_ns < last_ns):
                if msg.sequence < top_seq:
                    (s1, t1), (s2, t2) = (msg.sequence, msg.log_time_ns), (top_seq, top_ns)
                else:
                    (s1, t1), (s2, t2) = (top_seq, top_ns), (msg.sequence, msg.log_time_ns)
                if t1 == t2:
                    raise RecordingError(
                        f"{path}: frames {s1} and {s2} share the time {t1} ns out of frame "
                        f"order (frame {s2} is written first); the log's frames are out of order"
                    )
                raise RecordingError(
                    f"{path}: frame {s2} (t={t2} ns) is earlier than frame {s1} "
                    f"(t={t1} ns), which comes before it: times run backwards"
                )
            if msg.sequence > top_seq:
                top_seq, top_ns = msg.sequence, msg.log_time_ns
            last_ns = msg.log_time_ns
        yield msg


def label_rooms(path: Path, metadata: Metadata) -> set[str] | None:
    """The rooms of a log's label set (its metadata); None when it states none or the
    record is damaged (reading its frames says what is wrong)."""
    try:
        labels = label_set_stated(path, metadata)
        return None if labels is None else {PlaceLabel.parse(label).room for label in labels}
    except (StreamplaceError, ValueError):
        return None


class _Labelled(Protocol):
    """An input as :func:`check_rooms` sees it (:class:`~.source.LogInput`,
    :class:`~.source.RecordingInput`)."""

    name: str
    metadata: Metadata  #: a log's records; none for a recording

    def label_rooms(self) -> set[str] | None: ...


def check_rooms(
    inputs: Sequence[_Labelled],
    rooms: tuple[str, ...],
    warn: Callable[[str], None],
) -> list[set[str]]:
    """Refuse, before any frame, an input whose label set shares no room with the model;
    say which of its rooms the model does not know. Returns, per input, the unknown rooms
    said."""
    said: list[set[str]] = []
    for source in inputs:
        path = Path(source.name)
        log_rooms = source.label_rooms() or set()
        if log_rooms and not log_rooms & set(rooms):
            if source.metadata:
                _check_first_label(path, source.metadata)  # the label set may be what is wrong
            raise UsageError(
                f"{path}: the log's rooms {sorted(log_rooms)} are none of the model's rooms "
                f"{list(rooms)}; was the model trained on another lab?"
            )
        unknown = sorted(log_rooms - set(rooms))
        if unknown:
            warn(f"{path}: rooms {unknown} are not among the model's; their frames count as wrong")
        said.append(set(unknown))
    return said


def _check_first_label(path: Path, metadata: Metadata) -> None:
    """Refuse a log whose first label is outside the label set it states (an edited label
    set, not another lab): the reader refuses it so at that frame."""
    try:
        stated = label_set_stated(path, metadata)
        first = next(iter_raw(path, [LABEL_TOPIC]), None)
        label = None if first is None else decode_label(first.data)[0]
    except (StreamplaceError, ValueError):
        return  # a damaged log: reading its frames says what is wrong
    if label is not None and stated is not None and label.text not in stated:
        raise RecordingError(
            f"{path}: frame {first.sequence if first else 0} is labelled {label.text}, which "
            f"the log's label set {sorted(stated)} does not hold"
        )


def check_decoded(path: Path, frames: int, skipped: int, first: str | None) -> None:
    """Refuse a log of whose ``frames`` replayed too few decode (``first``: the first
    skipped frame and why)."""
    if frames == 0 or skipped == 0:
        return
    decoded = frames - skipped
    if decoded < MIN_DECODED_SHARE * frames:
        some = "none" if decoded == 0 else f"only {decoded}"
        raise RecordingError(
            f"{path}: {some} of the {frames} frames replayed decode (a replay needs "
            f"{MIN_DECODED_SHARE:.0%}): corrupt JPEG payloads (first: {first})"
        )
