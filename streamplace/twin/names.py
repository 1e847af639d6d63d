"""The names of the twin's outputs, in one place.

- ``seq<N>_<cond><K>``: COLD's sequence folders (Ullah et al. 2007): sequence number N,
  lighting condition, and K, the run under that condition. The pattern is the reader's,
  :mod:`streamplace.cold`'s.
- COLD's odd sequence numbers follow the standard path, the even ones the extended path.
- ``twin.json``: the marker file of a rendered sequence, holding how it was made.
"""

from __future__ import annotations

from streamplace.cold import _SEQ_RE

#: The marker file of a rendered sequence (``streamplace.logs.pack`` reads its presence).
MARKER = "twin.json"

#: A COLD sequence folder name, ``seq<N>_<cond><K>`` (groups num, cond, k): the reader's
#: own pattern, so that the twin writes exactly the names it reads.
SEQUENCE_NAME = _SEQ_RE


def sequence_name(number: int, condition: str, run: int) -> str:
    """``seq<number>_<condition><run>``."""
    return f"seq{number}_{condition}{run}"


def path_kind(number: int) -> str:
    """COLD's odd sequences follow the standard path, even ones the extended path."""
    return "standard" if number % 2 == 1 else "extended"
