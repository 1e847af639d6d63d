"""Hypothesis strategies that damage a JSON document the way a hand edit, a bug or an
attacker could: one field anywhere in it removed, retyped or set out of range."""

from __future__ import annotations

import copy
from typing import Any

from hypothesis import strategies as st

#: Values of every JSON type, in and out of range (NaN and infinities included).
VALUES: st.SearchStrategy[Any] = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**12), 10**12),
    st.sampled_from([-1, 0, 1, 2, 3, 4, 2**32, -(2**63)]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, 0.5, 1.0, 1.5, -0.5]),
    st.text(max_size=6),
    st.lists(st.one_of(st.integers(-2, 5), st.floats(-1, 2), st.text(max_size=2)), max_size=5),
    st.dictionaries(st.text(max_size=3), st.integers(-2, 5), max_size=2),
)


@st.composite
def mutated(draw: st.DrawFn, doc: Any) -> Any:
    """A copy of ``doc`` with one value somewhere in it removed or replaced."""
    out = copy.deepcopy(doc)
    parent: Any = None
    key: Any = None
    node = out
    while isinstance(node, (dict, list)) and node:
        keys = sorted(node) if isinstance(node, dict) else list(range(len(node)))
        parent, key = node, draw(st.sampled_from(keys))
        node = node[key]
        if draw(st.booleans()):
            break
    if parent is None:
        return draw(VALUES)
    if draw(st.sampled_from(["remove", "replace", "replace"])) == "remove":
        del parent[key]
    else:
        parent[key] = draw(VALUES)
    return out
