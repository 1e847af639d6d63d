"""``ROOMS.csv`` (:mod:`streamplace.bags.rooms`): a drive labelled by time intervals.

Every refusal is one DatasetError line naming ``file:line`` (or the file, when it has no
line to name) and what is wrong, each beside a valid control that differs from it only in
what is wrong. Round trips are properties: what :func:`write_rooms` writes reads back as the
same intervals, exactly; :func:`segments` of per-frame decisions gives each frame's room back
at its time (:func:`room_at`, :class:`Rooms`).
"""

from __future__ import annotations

import itertools
import math
import os
import tempfile
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from streamplace.bags.intervals import HEADER_LINE, MAX_SECONDS, RoomInterval
from streamplace.bags.rooms import (
    Rooms,
    format_rooms,
    read_rooms,
    room_at,
    segments,
    write_rooms,
)
from streamplace.cold.names import CATEGORIES, MAX_LINE_BYTES, MAX_STAMP_NS
from streamplace.errors import DatasetError, UsageError

HEAD = HEADER_LINE + "\n"


def rooms_file(folder: Path, text: str | bytes, name: str = "ROOMS.csv") -> Path:
    path = folder / name
    path.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return path


def refused(path: Path, line: int | None, *fragments: str) -> str:
    """The one-line message reading ``path`` gives, which names ``path:line``."""
    with pytest.raises(DatasetError) as info:
        read_rooms(path)
    message = str(info.value)
    assert "\n" not in message and "\r" not in message, message
    prefix = f"{path}:{line}: " if line is not None else f"{path}: "
    assert message.startswith(prefix), message
    for fragment in fragments:
        assert fragment in message, message
    return message


# --- what is read ----------------------------------------------------------------------


def test_the_documented_example_is_read(tmp_path: Path) -> None:
    path = rooms_file(tmp_path, HEAD + "0.0,12.5,CR-A\n12.5,31.25,1PO1-A\n40.0,52.0,CR-A\n")
    assert read_rooms(path) == (
        RoomInterval(0.0, 12.5, "CR-A"),
        RoomInterval(12.5, 31.25, "1PO1-A"),
        RoomInterval(40.0, 52.0, "CR-A"),
    )


def test_bom_crlf_blank_lines_comments_spaces_and_no_final_newline_are_read(
    tmp_path: Path,
) -> None:
    text = (
        "\ufeff# drive of 3 May, corrected by hand\r\n"
        "\r\n"
        " start_s , end_s ,\troom\r\n"
        "   \r\n"
        "0, 1.5 ,CR\r\n"
        "  # the kitchen, Ljubljana style (no part)\r\n"
        "1.5,2e1,KT1\r\n"
        "\r\n"
        ".5e2,+60.,1PO1-B"
    )
    assert read_rooms(rooms_file(tmp_path, text)) == (
        RoomInterval(0.0, 1.5, "CR"),
        RoomInterval(1.5, 20.0, "KT1"),
        RoomInterval(50.0, 60.0, "1PO1-B"),
    )


def test_a_bom_before_the_header_is_read(tmp_path: Path) -> None:
    path = rooms_file(tmp_path, "\ufeff" + HEAD + "0,1,CR-A\n")
    assert read_rooms(path) == (RoomInterval(0.0, 1.0, "CR-A"),)


def test_every_category_and_form_of_label_is_a_room(tmp_path: Path) -> None:
    labels = [
        code + inst + part for code in CATEGORIES for inst in ("", "2") for part in ("", "-B")
    ]
    body = "".join(f"{i},{i + 1},{label}\n" for i, label in enumerate(labels))
    got = read_rooms(rooms_file(tmp_path, HEAD + body))
    assert [iv.room for iv in got] == labels


def test_minus_zero_is_read_as_zero(tmp_path: Path) -> None:
    (interval,) = read_rooms(rooms_file(tmp_path, HEAD + "-0,1,CR\n"))
    assert interval.start_s == 0.0 and math.copysign(1.0, interval.start_s) == 1.0


def test_touching_intervals_are_read(tmp_path: Path) -> None:
    got = read_rooms(rooms_file(tmp_path, HEAD + "0,1,CR\n1,2,CR\n2,3,KT\n"))
    assert [(iv.start_s, iv.end_s) for iv in got] == [(0, 1), (1, 2), (2, 3)]


# --- what is refused, each beside its control -------------------------------------------

# (what, file text, line named, fragments of the message, the control that is read)
REFUSALS = [
    (
        "another header",
        "start,end,room\n0,1,CR\n",
        1,
        ["expected the header 'start_s,end_s,room'", "'start,end,room'"],
        HEAD + "0,1,CR\n",
    ),
    (
        "header in capitals",
        "START_S,END_S,ROOM\n0,1,CR\n",
        1,
        ["expected the header 'start_s,end_s,room'"],
        HEAD + "0,1,CR\n",
    ),
    (
        "no header",
        "0,1,CR\n",
        1,
        ["expected the header 'start_s,end_s,room'", "the first line is the header"],
        HEAD + "0,1,CR\n",
    ),
    (
        "header after a comment",
        "# notes\n\nstart_s;end_s;room\n0,1,CR\n",
        3,
        ["expected the header"],
        "# notes\n\n" + HEAD + "0,1,CR\n",
    ),
    (
        "start not a number",
        HEAD + "0,1,CR\nabc,2,KT\n",
        3,
        ["start_s 'abc' is not a number", "seconds from the recording's first message"],
        HEAD + "0,1,CR\n1,2,KT\n",
    ),
    ("end not a number", HEAD + "0,1s,CR\n", 2, ["end_s '1s' is not a number"], HEAD + "0,1,CR\n"),
    ("end empty", HEAD + "0,,CR\n", 2, ["end_s is empty"], HEAD + "0,1,CR\n"),
    ("other digits", HEAD + "0,\u0663,CR\n", 2, ["is not a number"], HEAD + "0,3,CR\n"),
    ("underscores", HEAD + "0,1_0,CR\n", 2, ["'1_0' is not a number"], HEAD + "0,10,CR\n"),
    ("hex float", HEAD + "0,0x1p3,CR\n", 2, ["is not a number"], HEAD + "0,8,CR\n"),
    ("start NaN", HEAD + "nan,1,CR\n", 2, ["start_s 'nan' is not finite"], HEAD + "0,1,CR\n"),
    ("end inf", HEAD + "0,inf,CR\n", 2, ["end_s 'inf' is not finite"], HEAD + "0,1,CR\n"),
    ("end -Infinity", HEAD + "0,-Infinity,CR\n", 2, ["is not finite"], HEAD + "0,1,CR\n"),
    (
        "end overflows",
        HEAD + "0,1e999,CR\n",
        2,
        ["end_s '1e999' is beyond the latest time of a recording (9223372036.854776 s)"],
        HEAD + "0,1e9,CR\n",
    ),
    (
        "end in nanoseconds",
        HEAD + "0,1.7e18,CR\n",
        2,
        ["end_s 1.7e+18 is beyond the latest time", "times are in seconds"],
        HEAD + "0,1.7e9,CR\n",
    ),
    (
        "start in nanoseconds",
        HEAD + "1.7e18,1.8e18,CR\n",
        2,
        ["start_s 1.7e+18 is beyond the latest time"],
        HEAD + "1.7e9,1.8e9,CR\n",
    ),
    (
        "the latest time",
        HEAD + "0,9223372037,CR\n",
        2,
        ["end_s 9223372037.0 is beyond"],
        HEAD + "0,9223372036.854776,CR\n",
    ),
    (
        "end before start",
        HEAD + "5,4,CR\n",
        2,
        ["end_s 4.0 is not after start_s 5.0", "end_s > start_s"],
        HEAD + "5,6,CR\n",
    ),
    (
        "empty interval",
        HEAD + "5,5,CR\n",
        2,
        ["end_s 5.0 is not after start_s 5.0"],
        HEAD + "5,5.5,CR\n",
    ),
    (
        "negative start",
        HEAD + "-1,1,CR\n",
        2,
        ["start_s -1.0 is negative", "0 or more"],
        HEAD + "0,1,CR\n",
    ),
    (
        "overlap",
        HEAD + "0,2,CR\n\n1.5,3,KT1\n",
        4,
        ["[1.5, 3.0) overlaps the one on line 2 ([0.0, 2.0))"],
        HEAD + "0,2,CR\n\n2,3,KT1\n",
    ),
    (
        "inside the one before",
        HEAD + "0,10,CR\n2,3,KT1\n",
        3,
        ["overlaps the one on line 2"],
        HEAD + "0,2,CR\n2,3,KT1\n",
    ),
    (
        "unsorted",
        HEAD + "5,6,CR\n# moved\n0,1,KT1\n",
        4,
        ["starts at 0.0, before the one on line 2", "in order of start_s"],
        HEAD + "0,1,KT1\n# moved\n5,6,CR\n",
    ),
    (
        "a name, not a label",
        HEAD + "0,1,kitchen\n",
        2,
        ["room 'kitchen' is not a COLD room label", "<category><instance>[-<part>]", "KT"],
        HEAD + "0,1,KT1\n",
    ),
    (
        "a label in small letters",
        HEAD + "0,1,cr-a\n",
        2,
        ["room 'cr-a' is not a COLD room label", "codes are in capitals: CR-A"],
        HEAD + "0,1,CR-A\n",
    ),
    (
        "an unknown category",
        HEAD + "0,1,XY1-A\n",
        2,
        ["room 'XY1-A' is not a COLD room label", "category one of CR, PA, 1PO"],
        HEAD + "0,1,CR1-A\n",
    ),
    ("an empty room", HEAD + "0,1,\n", 2, ["room is empty"], HEAD + "0,1,CR\n"),
    (
        "a comment after the room",
        HEAD + "0,1,CR # corridor\n",
        2,
        ["room 'CR # corridor' is not a COLD room label"],
        HEAD + "# corridor\n0,1,CR\n",
    ),
    (
        "a quoted room",
        HEAD + '0,1,"CR"\n',
        2,
        ["room '\"CR\"' is not a COLD room label"],
        HEAD + "0,1,CR\n",
    ),
    ("two fields", HEAD + "0,1\n", 2, ["expected 3 fields", "got 2", "'0,1'"], HEAD + "0,1,CR\n"),
    ("four fields", HEAD + "0,1,CR,x\n", 2, ["expected 3 fields", "got 4"], HEAD + "0,1,CR\n"),
    (
        "semicolons",
        HEAD + "0;1;CR\n",
        2,
        ["expected 3 fields", "got 1"],
        HEAD + "0,1,CR\n",
    ),
    (
        "a second header",
        HEAD + "0,1,CR\n" + HEAD + "1,2,KT\n",
        3,
        ["a second header"],
        HEAD + "0,1,CR\n1,2,KT\n",
    ),
    (
        "the header only",
        "# nothing yet\n" + HEAD + "\n# none\n",
        2,
        ["the header but no intervals"],
        "# nothing yet\n" + HEAD + "0,1,CR\n# none\n",
    ),
]


@pytest.mark.parametrize(
    ("text", "line", "fragments", "control"),
    [pytest.param(*case[1:], id=case[0]) for case in REFUSALS],
)
def test_a_malformed_line_is_refused_naming_file_and_line(
    tmp_path: Path, text: str, line: int, fragments: list[str], control: str
) -> None:
    refused(rooms_file(tmp_path, text), line, *fragments)
    assert read_rooms(rooms_file(tmp_path, control, "control.csv"))


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n", "\ufeff", "  \r\n"])
def test_an_empty_file_is_refused(tmp_path: Path, text: str) -> None:
    refused(rooms_file(tmp_path, text), None, "empty rooms file", "'start_s,end_s,room'")
    assert read_rooms(rooms_file(tmp_path, text + HEAD + "0,1,CR\n", "control.csv"))


def test_a_line_that_is_not_utf8_is_refused(tmp_path: Path) -> None:
    refused(rooms_file(tmp_path, HEAD.encode() + b"0,1,CR\n1,2,K\xffT\n"), 3, "not UTF-8")
    assert read_rooms(rooms_file(tmp_path, HEAD + "0,1,CR\n1,2,KT\n", "control.csv"))


def test_a_line_too_long_is_refused(tmp_path: Path) -> None:
    long = HEAD + "0,1,CR" + " " * MAX_LINE_BYTES + "\n"
    refused(rooms_file(tmp_path, long), 2, f"longer than {MAX_LINE_BYTES} bytes")
    fits = HEAD + "0,1,CR" + " " * (MAX_LINE_BYTES - 10) + "\n"
    assert read_rooms(rooms_file(tmp_path, fits, "control.csv")) == (RoomInterval(0, 1, "CR"),)


def test_a_long_line_is_quoted_short(tmp_path: Path) -> None:
    message = refused(rooms_file(tmp_path, HEAD + "0,1," + "x" * 3000 + "\n"), 2)
    assert len(message) < len(str(tmp_path)) + 400, message


def test_a_missing_file_a_folder_and_a_pipe_are_refused(tmp_path: Path) -> None:
    refused(tmp_path / "absent.csv", None, "cannot open rooms file", "No such file")
    folder = tmp_path / "ROOMS.csv"
    folder.mkdir()
    refused(folder, None, "a folder, not a rooms file")
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    refused(fifo, None, "not a regular file")
    assert read_rooms(rooms_file(tmp_path, HEAD + "0,1,CR\n", "control.csv"))


# --- writing ---------------------------------------------------------------------------


def test_write_gives_the_format_and_reads_back(tmp_path: Path) -> None:
    intervals = (
        RoomInterval(0.0, 12.5, "CR-A"),
        RoomInterval(12.5, 31.25, "1PO1-A"),
        RoomInterval(40.0, 52.0, "CR-A"),
    )
    path = tmp_path / "ROOMS.csv"
    write_rooms(path, intervals)
    assert path.read_text(encoding="utf-8") == (
        "start_s,end_s,room\n0.0,12.5,CR-A\n12.5,31.25,1PO1-A\n40.0,52.0,CR-A\n"
    )
    assert read_rooms(path) == intervals
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".partial")]


def test_write_takes_ints_numpy_floats_and_minus_zero_as_plain_floats(tmp_path: Path) -> None:
    path = tmp_path / "ROOMS.csv"
    mixed = [
        RoomInterval(-0.0, np.float64(1.5), "CR"),  # type: ignore[arg-type]
        RoomInterval(2, 3, "KT"),  # type: ignore[arg-type]
    ]
    write_rooms(path, mixed)
    assert path.read_text() == HEAD + "0.0,1.5,CR\n2.0,3.0,KT\n"


def test_an_existing_output_is_refused_unless_force(tmp_path: Path) -> None:
    path = rooms_file(tmp_path, "precious\n")
    with pytest.raises(UsageError, match="output exists; pass force"):
        write_rooms(path, [RoomInterval(0, 1, "CR")])
    assert path.read_text() == "precious\n"
    write_rooms(path, [RoomInterval(0, 1, "CR")], force=True)
    assert read_rooms(path) == (RoomInterval(0.0, 1.0, "CR"),)


def test_a_link_is_refused_as_output_force_or_not(tmp_path: Path) -> None:
    target = rooms_file(tmp_path, "precious\n", "target.csv")
    link = tmp_path / "ROOMS.csv"
    link.symlink_to(target)
    with pytest.raises(UsageError, match="symbolic link"):
        write_rooms(link, [RoomInterval(0, 1, "CR")], force=True)
    assert target.read_text() == "precious\n" and link.is_symlink()


@pytest.mark.parametrize(
    ("intervals", "fragment"),
    [
        ([], "no intervals"),
        ([RoomInterval(0, 1, "kitchen")], "interval 1: room 'kitchen' is not a COLD room label"),
        ([RoomInterval(0, 1, "CR\n2,3,KT")], "is not a COLD room label"),
        ([RoomInterval(0, 1, "CR"), RoomInterval(0.5, 2, "KT")], "interval 2: interval [0.5"),
        ([RoomInterval(2, 3, "CR"), RoomInterval(0, 1, "KT")], "before the one on interval 1"),
        ([RoomInterval(1, 1, "CR")], "end_s 1.0 is not after start_s 1.0"),
        ([RoomInterval(-1, 1, "CR")], "is negative"),
        ([RoomInterval(0, math.inf, "CR")], "end_s inf is not finite"),
        ([RoomInterval(math.nan, 1, "CR")], "start_s nan is not finite"),
    ],
)
def test_intervals_the_format_cannot_hold_are_not_written(
    tmp_path: Path, intervals: list[RoomInterval], fragment: str
) -> None:
    path = tmp_path / "ROOMS.csv"
    with pytest.raises(ValueError) as info:
        write_rooms(path, intervals)
    assert fragment in str(info.value), str(info.value)
    assert list(tmp_path.iterdir()) == []
    write_rooms(path, [RoomInterval(0, 1, "CR")])  # the output was not claimed
    assert read_rooms(path)


# --- looking up a room -----------------------------------------------------------------

LOOKUP = (
    RoomInterval(0.0, 1.0, "CR-A"),
    RoomInterval(1.0, 2.0, "KT1-A"),
    RoomInterval(3.0, 4.0, "CR-A"),
)


@pytest.mark.parametrize(
    ("t_s", "room"),
    [
        (-1.0, None),  # before the first
        (-0.0, "CR-A"),  # start included
        (0.0, "CR-A"),
        (0.5, "CR-A"),
        (math.nextafter(1.0, 0.0), "CR-A"),
        (1.0, "KT1-A"),  # end excluded: the next one's start
        (math.nextafter(2.0, 0.0), "KT1-A"),
        (2.0, None),  # end excluded, a gap after
        (2.5, None),
        (3.0, "CR-A"),
        (4.0, None),  # the last end, excluded
        (1e300, None),
        (math.inf, None),
        (-math.inf, None),
        (math.nan, None),
    ],
)
def test_room_at_edges(t_s: float, room: str | None) -> None:
    assert room_at(LOOKUP, t_s) == room
    assert Rooms(LOOKUP).at(t_s) == room


def test_room_at_nothing_is_none() -> None:
    assert room_at((), 0.0) is None
    assert Rooms(()).at(0.0) is None and len(Rooms(())) == 0


def test_rooms_checks_its_intervals(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="interval 2: interval"):
        Rooms((RoomInterval(0, 2, "CR"), RoomInterval(1, 3, "KT")))
    rooms = Rooms([RoomInterval(0, 2, "CR"), RoomInterval(2, 3, "KT")])  # type: ignore[arg-type]
    assert isinstance(rooms.intervals, tuple) and len(rooms) == 2
    path = rooms_file(tmp_path, HEAD + "0,2,CR\n2,3,KT\n")
    assert Rooms.read(path) == rooms and Rooms.read(path).at(2.0) == "KT"


# --- from per-frame decisions ----------------------------------------------------------


def test_segments_merge_runs_and_leave_unknown_frames_out() -> None:
    times = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 10.0]
    rooms = ["CR", "CR", None, "KT1", "KT1", "CR", "CR", "CR"]
    # the last interval ends one median frame interval (1 s) after the last frame
    assert segments(times, rooms) == (
        RoomInterval(0.0, 2.0, "CR"),
        RoomInterval(3.0, 5.0, "KT1"),
        RoomInterval(5.0, 11.0, "CR"),
    )


def test_segments_of_one_room_around_unknown_frames_are_two_intervals() -> None:
    assert segments([0, 1, 2, 3], ["CR", None, None, "CR"], end_s=3.5) == (
        RoomInterval(0.0, 1.0, "CR"),
        RoomInterval(3.0, 3.5, "CR"),
    )


def test_segments_end_at_end_s_when_given() -> None:
    assert segments([0.0, 0.1], ["CR", "KT"], end_s=7.0) == (
        RoomInterval(0.0, 0.1, "CR"),
        RoomInterval(0.1, 7.0, "KT"),
    )
    assert segments([5.0], ["CR"], end_s=6.0) == (RoomInterval(5.0, 6.0, "CR"),)


def test_segments_end_at_the_latest_time_at_most() -> None:
    got = segments([0.0, 10.0, MAX_SECONDS - 1], ["CR", "CR", "KT"])
    assert got[-1] == RoomInterval(MAX_SECONDS - 1, MAX_SECONDS, "KT")
    with pytest.raises(ValueError, match="the latest: give end_s"):
        segments([0.0, MAX_SECONDS], ["CR", "KT"])


def test_segments_of_nothing_decided_are_empty() -> None:
    assert segments([], []) == ()
    assert segments([0.0, 1.0], [None, None]) == ()
    assert segments([0.0], [None], end_s=1.0) == ()


def test_segments_end_after_the_last_frame_even_when_frames_are_dense_early() -> None:
    # the median frame interval is below the last time's precision: still after it
    times = [0.0, 1e-300, 2e-300, 3e-300, 1e9]
    got = segments(times, ["CR"] * 4 + ["KT"])
    assert got[-1] == RoomInterval(1e9, math.nextafter(1e9, math.inf), "KT")
    assert room_at(got, 1e9) == "KT"


@pytest.mark.parametrize(
    ("times", "rooms", "kwargs", "fragment"),
    [
        ([0.0, 1.0], ["CR"], {}, "2 times but 1 rooms"),
        ([0.0, 0.0], ["CR", "CR"], {}, "frame 1: time 0.0 is not after"),
        ([1.0, 0.5], ["CR", "CR"], {}, "frame 1: time 0.5 is not after"),
        ([-1.0, 0.5], ["CR", "CR"], {}, "frame 0: time -1.0 is not a time in [0, 9223372036"),
        ([0.0, 1e10], ["CR", "CR"], {}, "frame 1: time 10000000000.0 is not a time in"),
        ([0.0, math.nan], ["CR", "CR"], {}, "frame 1: time nan"),
        ([0.0, 1.0], ["CR", "kitchen"], {}, "frame 1: room 'kitchen' is not a COLD room label"),
        ([0.0, 1.0], ["CR", ""], {}, "frame 1: room is empty"),
        ([0.0], ["CR"], {}, "give end_s"),
        ([0.0, 1.0], ["CR", "CR"], {"end_s": 1.0}, "end_s 1.0 is not a time after the last"),
        ([0.0, 1.0], ["CR", "CR"], {"end_s": math.inf}, "is not a time after the last"),
    ],
)
def test_segments_refuse_what_no_drive_gives(
    times: list[float], rooms: list[str | None], kwargs: dict[str, float], fragment: str
) -> None:
    with pytest.raises(ValueError) as info:
        segments(times, rooms, **kwargs)
    assert fragment in str(info.value), str(info.value)


# --- properties ------------------------------------------------------------------------

LABELS = st.sampled_from(["CR", "CR-A", "1PO1-B", "KT1", "2PO2-A", "LAB", "TL-B"])
TIMES = st.floats(min_value=0.0, max_value=MAX_SECONDS, allow_subnormal=True)


@st.composite
def labellings(draw: st.DrawFn) -> tuple[RoomInterval, ...]:
    """Valid intervals: sorted distinct boundaries, each gap between two either an interval
    (touching its neighbours) or unlabelled."""
    bounds = sorted(draw(st.lists(TIMES, min_size=2, max_size=30, unique=True)))
    out = []
    for a, b in itertools.pairwise(bounds):
        if draw(st.booleans()):
            out.append(RoomInterval(a, b, draw(LABELS)))
    if not out:
        out.append(RoomInterval(bounds[0], bounds[1], draw(LABELS)))
    return tuple(out)


@given(labellings())
def test_what_is_written_reads_back_exactly(intervals: tuple[RoomInterval, ...]) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "ROOMS.csv"
        write_rooms(path, intervals)
        got = read_rooms(path)
    assert got == intervals
    assert all(
        type(v) is float and math.copysign(1.0, v) == 1.0
        for iv in got
        for v in (iv.start_s, iv.end_s)
    )


@given(st.integers(0, MAX_STAMP_NS - 2 * 10**9))
def test_whole_nanoseconds_are_written_with_at_most_nine_decimals(n: int) -> None:
    text = format_rooms([RoomInterval(n / 1e9, n / 1e9 + 1.0, "CR")])
    number = text.splitlines()[1].split(",")[0]
    if "e" not in number:
        assert len(number.split(".")[1]) <= 9, number
    if n < 2**23 * 10**9:  # below 2**23 s (97 days) a float tells every nanosecond apart
        assert Decimal(number) * 10**9 == n, number


@given(labellings(), st.lists(TIMES, max_size=30))
def test_room_at_is_a_linear_search(
    intervals: tuple[RoomInterval, ...], extra: list[float]
) -> None:
    probes = [*extra] + [t for iv in intervals for t in (iv.start_s, iv.end_s)]
    rooms = Rooms(intervals)
    for t in probes:
        want = next((iv.room for iv in intervals if iv.start_s <= t < iv.end_s), None)
        assert room_at(intervals, t) == want
        assert rooms.at(t) == want


@st.composite
def drives(draw: st.DrawFn) -> tuple[list[float], list[str | None]]:
    # up to a few years of recording, so that end_s (below) stays in range
    frame_times = st.floats(min_value=0.0, max_value=1e8, allow_subnormal=True)
    times = sorted(draw(st.lists(frame_times, min_size=2, max_size=60, unique=True)))
    # few rooms, so that runs form
    rooms = draw(
        st.lists(
            st.sampled_from([None, "CR", "KT1", "2PO1-A"]),
            min_size=len(times),
            max_size=len(times),
        )
    )
    return times, rooms


@given(drives(), st.booleans())
def test_segments_give_each_frame_its_room_back(
    drive: tuple[list[float], list[str | None]], with_end: bool
) -> None:
    times, rooms = drive
    end_s = times[-1] * 2 + 1 if with_end else None
    intervals = segments(times, rooms, end_s=end_s)
    for t, room in zip(times, rooms, strict=True):
        assert room_at(intervals, t) == room
    # merged: two touching intervals never share a room, and each starts at a frame
    for a, b in itertools.pairwise(intervals):
        assert not (a.end_s == b.start_s and a.room == b.room)
    assert {iv.start_s for iv in intervals} <= set(times)
    if any(room is not None for room in rooms):
        assert Rooms(format_and_read(intervals)).intervals == intervals


def format_and_read(intervals: tuple[RoomInterval, ...]) -> tuple[RoomInterval, ...]:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "ROOMS.csv"
        path.write_text(format_rooms(intervals), encoding="utf-8")
        return read_rooms(path)
