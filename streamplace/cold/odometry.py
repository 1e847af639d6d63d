"""Wheel odometry of a COLD sequence: ``odom_scans/odom.tdf``, CURE's TimestampedData text.

- :func:`read_odometry`: the readings, lazily, each line checked;
- :func:`format_odom_line`: a line of it, as the twin writes them.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from streamplace.cold.names import MAX_STAMP_NS, Pose, open_text, text_lines
from streamplace.errors import DatasetError, where

# odom.tdf (CURE TimestampedData text): whitespace-separated fields; counting from 0,
# seconds are field 3, microseconds field 4, and x, y, theta are fields 8, 9 and 11.
_ODOM_MIN_FIELDS = 12


def format_odom_line(stamp_ns: int, pose: Pose) -> str:
    """One line of ``odom.tdf`` in the CURE field order that :func:`read_odometry` reads."""
    sec, rest = divmod(stamp_ns, 1_000_000_000)
    fields = ["ODOMETRY", "0", "0", str(sec), str(rest // 1_000), "3", "0", "0"]
    fields += [f"{pose.x:.6f}", f"{pose.y:.6f}", "0", f"{pose.yaw:.6f}"]
    return " ".join(fields)


@dataclass(frozen=True)
class OdomSample:
    """One wheel-odometry reading from ``odom.tdf``, in the odometry frame."""

    stamp_ns: int
    pose: Pose


def read_odometry(path: Path) -> Iterator[OdomSample]:
    """Parse ``odom_scans/odom.tdf`` lazily. A :class:`DatasetError` names the file (and the
    line) when it is a folder or not a regular file, holds no readings, has a malformed
    line, or its times go backwards. Equal times are accepted: they keep the merge with the
    frames in order, and no real ``odom.tdf`` is at hand to show that COLD never has them."""
    handle = open_text(path, "odometry file")
    with handle:
        last_ns, last_line = -1, 0
        for lineno, raw in text_lines(handle, path, "odometry file", "an odometry record"):
            fields = raw.split()
            if not fields or fields[0].startswith("#"):
                continue
            if len(fields) < _ODOM_MIN_FIELDS:
                raise DatasetError(
                    f"{where(path, lineno)}: odometry record has {len(fields)} fields, "
                    f"expected at least {_ODOM_MIN_FIELDS}"
                )
            try:
                sec, usec = _integer(fields[3]), _integer(fields[4])
                pose = Pose(float(fields[8]), float(fields[9]), float(fields[11]))
            except ValueError:
                raise DatasetError(
                    f"{where(path, lineno)}: odometry time or pose is not a number"
                ) from None
            if not all(math.isfinite(v) for v in pose):
                raise DatasetError(f"{where(path, lineno)}: odometry pose is not finite")
            if not 0 <= usec < 1_000_000:
                raise DatasetError(f"{where(path, lineno)}: microseconds {usec} out of range")
            stamp_ns = sec * 1_000_000_000 + usec * 1_000
            if not 0 <= stamp_ns <= MAX_STAMP_NS:
                raise DatasetError(f"{where(path, lineno)}: odometry time {sec} s is out of range")
            if stamp_ns < last_ns:
                raise DatasetError(
                    f"{where(path, lineno)}: odometry time goes backwards ({sec}.{usec:06d} s "
                    f"comes after the reading on line {last_line})"
                )
            last_ns, last_line = stamp_ns, lineno
            yield OdomSample(stamp_ns, pose)
        if last_line == 0:
            raise DatasetError(f"{path}: no odometry readings in the file")


def _integer(text: str) -> int:
    """An integer written in ASCII digits, with an optional sign (not "1_0" or other
    scripts' digits, which int() takes); ValueError otherwise."""
    digits = text[1:] if text[:1] in "+-" else text
    if not (digits.isascii() and digits.isdigit()) or len(digits) > 30:
        raise ValueError(text)
    return int(text)
