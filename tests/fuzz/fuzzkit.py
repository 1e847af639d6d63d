"""Shared pieces of the fuzz tests: mutations of valid files, a scratch folder, and the one
rule every fuzz test checks: a correct result, or a StreamplaceError with a one-line
message (anything else, a traceback of another type, fails the test)."""

from __future__ import annotations

import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from hypothesis import strategies as st

from streamplace.errors import StreamplaceError, StreamplaceWarning

T = TypeVar("T")

SCRATCH = Path(tempfile.mkdtemp(prefix="streamplace-fuzz-"))


def scratch(name: str, data: bytes) -> Path:
    """``data`` written to ``name`` in a scratch folder (overwritten each example)."""
    path = SCRATCH / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def outcome(fn: Callable[[], T], family: type[StreamplaceError] = StreamplaceError) -> T | None:
    """``fn()``'s result, or None when it raised ``family`` with a one-line message.
    Any other exception propagates and fails the test."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", StreamplaceWarning)
            return fn()
    except family as exc:
        check_message(exc)
        return None


def check_message(exc: BaseException) -> None:
    text = str(exc)
    assert text.strip(), f"{type(exc).__name__} with an empty message"
    assert "\n" not in text and "\r" not in text, f"a message of several lines: {text!r}"


@st.composite
def mutated(draw: st.DrawFn, base: bytes, most: int = 4) -> bytes:
    """``base`` with up to ``most`` mutations: a byte flipped or set, a cut, an insertion,
    a deleted or a duplicated range. Positions are drawn over the whole file."""
    data = bytearray(base)
    for _ in range(draw(st.integers(1, most))):
        op = draw(st.sampled_from(["flip", "set", "cut", "insert", "delete", "repeat"]))
        n = len(data)
        at = draw(st.integers(0, max(n - 1, 0)))
        if op == "flip" and n:
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif op == "set" and n:
            data[at] = draw(st.sampled_from([0x00, 0xFF, 0x7F, 0x80, draw(st.integers(0, 255))]))
        elif op == "cut":
            del data[at:]
        elif op == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif op == "delete":
            del data[at : at + draw(st.integers(1, 64))]
        elif op == "repeat":
            data[at:at] = data[at : at + draw(st.integers(1, 64))]
    return bytes(data)
