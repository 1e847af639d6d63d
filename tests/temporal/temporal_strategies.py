"""Hypothesis strategies and a brute-force HMM oracle for the temporal tests."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import strategies as st

# Probabilities on a coarse grid with exact zeros: no values so tiny that a brute-force sum
# and a normalized recursion could disagree on whether something is zero.
weights = st.sampled_from([0.0, 0.0, 0.01, 0.1, 0.25, 0.5, 0.9, 1.0, 3.0])
# Likelihood entries over a wide range of magnitudes (the scale must never matter).
wild = st.one_of(
    st.just(0.0),
    st.floats(min_value=1e-300, max_value=1e300, allow_nan=False, allow_infinity=False),
    st.floats(min_value=0.0, max_value=1.0),
)


@st.composite
def stochastic(draw, n_rooms, zeros=True):
    """An (R, R) row-stochastic matrix, rows possibly with zeros."""
    rows = []
    for i in range(n_rooms):
        values = [draw(weights if zeros else weights.filter(bool)) for _ in range(n_rooms)]
        if sum(values) == 0.0:
            values[draw(st.integers(0, n_rooms - 1)) if zeros else i] = 1.0
        rows.append(values)
    matrix = np.array(rows, dtype=np.float64)
    return matrix / matrix.sum(axis=1, keepdims=True)


@st.composite
def dist(draw, n_rooms, positive=False):
    """An (R,) distribution."""
    values = [draw(weights.filter(bool) if positive else weights) for _ in range(n_rooms)]
    if sum(values) == 0.0:
        values[draw(st.integers(0, n_rooms - 1))] = 1.0
    array = np.array(values, dtype=np.float64)
    return array / array.sum()


@st.composite
def vector(draw, n_rooms, elements=weights):
    return np.array([draw(elements) for _ in range(n_rooms)], dtype=np.float64)


@st.composite
def hmm_case(draw, max_rooms=4, max_frames=6):
    """(likelihoods (N,R), matrices (N-1,R,R), prior (R,), observed (N,)) for brute force."""
    n_rooms = draw(st.integers(1, max_rooms))
    n_frames = draw(st.integers(1, max_frames))
    liks = np.stack([draw(vector(n_rooms)) for _ in range(n_frames)])
    matrices = np.array(
        [draw(stochastic(n_rooms)) for _ in range(n_frames - 1)], dtype=np.float64
    ).reshape(n_frames - 1, n_rooms, n_rooms)
    prior = draw(dist(n_rooms))
    observed = np.array([draw(st.booleans()) or draw(st.booleans()) for _ in range(n_frames)])
    return liks, matrices, prior, observed


def path_probabilities(liks, matrices, prior, observed=None):
    """{path: joint probability} for every room sequence (rejected frames: likelihood 1)."""
    n_frames, n_rooms = liks.shape
    effective = liks.copy()
    if observed is not None:
        effective[~observed] = 1.0
    table = {}
    for path in itertools.product(range(n_rooms), repeat=n_frames):
        p = prior[path[0]] * effective[0, path[0]]
        for t in range(1, n_frames):
            p *= matrices[t - 1][path[t - 1], path[t]] * effective[t, path[t]]
        table[path] = p
    return table


def prefixes_possible(liks, matrices, prior, observed=None):
    """True when every prefix 0..t of the sequence has positive total probability."""
    return all(
        sum(
            path_probabilities(
                liks[: t + 1], matrices[:t], prior, None if observed is None else observed[: t + 1]
            ).values()
        )
        > 0
        for t in range(liks.shape[0])
    )


def marginals(table, n_frames, n_rooms):
    """(N, R) marginals of the normalized path distribution."""
    out = np.zeros((n_frames, n_rooms))
    for path, p in table.items():
        for t, room in enumerate(path):
            out[t, room] += p
    return out / out.sum(axis=1, keepdims=True)


def is_distribution(belief, n_rooms):
    belief = np.asarray(belief)
    return (
        belief.shape == (n_rooms,)
        and belief.dtype == np.float64
        and bool(np.all(np.isfinite(belief)))
        and bool(np.all(belief >= 0.0))
        and abs(float(belief.sum()) - 1.0) < 1e-9
    )
