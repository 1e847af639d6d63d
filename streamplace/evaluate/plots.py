"""The report's figures, drawn with matplotlib (Agg, no window, no global pyplot state):

- :func:`plot_sweep`: accuracy against acceptance as the rejection threshold sweeps
  (thesis §5.5), one panel per normalization and feature mode, the threshold marked;
- :func:`plot_confusion`: the confusion matrices of one column (per frame, filtered);
- :func:`plot_timeline`: one test drive as thesis Fig. 5.8 draws it: the posterior of each
  room over time, then the decisions without threshold, with it, filtered, lagged and
  smoothed, against the truth.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from streamplace.atomic import atomic_file

#: Room colours (tab10 without its grey, which marks "no decision").
_ROOM_COLOURS = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#bcbd22",
    "#17becf",
)
_NONE = "#d9d9d9"  #: rejected / no decision
_CLASSIFIER_STYLE = {
    "softmax": ("#000000", "-", 2.0),
    "svm-poly2": ("#1f77b4", "--", 1.3),
    "knn-l1": ("#2ca02c", "-.", 1.3),
    "bagging": ("#9467bd", ":", 1.5),
    "adaboost": ("#d62728", (0, (5, 1, 1, 1)), 1.3),
    "thesis": ("#000000", ":", 1.8),
    "pixels-1nn": ("#8c564b", "-", 1.6),
    "pixels-logreg": ("#e377c2", (0, (3, 1)), 1.3),
}


def room_colour(i: int) -> str:
    return _ROOM_COLOURS[i % len(_ROOM_COLOURS)]


def _save(fig: Any, path: Path) -> None:
    """Write the figure as PNG, atomically."""
    with atomic_file(path) as stream:
        fig.savefig(stream, format="png", dpi=110)


def plot_sweep(
    path: Path,
    panels: Sequence[tuple[str, Mapping[str, Sequence[tuple[float, float, float]]]]],
    names: Mapping[str, str],
    threshold: float,
    filtered: Sequence[Mapping[str, float | None]],
) -> None:
    """One panel per (title, {classifier: [(threshold, acceptance, accuracy)...]}); each
    curve is marked at ``threshold``; ``filtered`` (one per panel) adds the filter's streams
    as points at full acceptance."""
    from matplotlib.figure import Figure

    n = len(panels)
    cols = min(n, 2)
    rows = -(-n // cols)
    fig = Figure(figsize=(5.6 * cols, 4.6 * rows), layout="constrained")
    grid = fig.subplots(rows, cols, squeeze=False)
    axes = [grid[i // cols][i % cols] for i in range(n)]
    for ax in [a for row in grid for a in row][n:]:
        ax.set_visible(False)
    for ax, (title, curves), streams in zip(axes, panels, filtered, strict=True):
        low = 1.0
        for name, points in curves.items():
            if not points:
                continue
            colour, style, width = _CLASSIFIER_STYLE.get(name, ("#7f7f7f", "-", 1.0))
            x = [100 * p[1] for p in points]
            y = [100 * p[2] for p in points]
            low = min(low, min(p[2] for p in points))
            ax.plot(x, y, color=colour, linestyle=style, linewidth=width, label=names[name])
            at = min(points, key=lambda p: abs(p[0] - threshold))
            ax.plot(
                [100 * at[1]],
                [100 * at[2]],
                "o",
                color=colour,
                markersize=6 if name == "softmax" else 4,
                markeredgecolor="white",
                zorder=5,
            )
            if name == "softmax":
                ax.annotate(
                    f"softmax at {threshold:g}:\n{100 * at[2]:.1f}% right, {100 * at[1]:.0f}% kept",
                    (100 * at[1], 100 * at[2]),
                    textcoords="offset points",
                    xytext=(-60, -48),
                    ha="center",
                    fontsize=8,
                    bbox={"boxstyle": "round", "fc": "white", "ec": "#999999", "alpha": 0.9},
                    arrowprops={"arrowstyle": "->", "color": "#555555"},
                )
        markers = (("s", "#e6550d"), ("^", "#31a354"), ("D", "#756bb1"))
        for (label, value), (marker, colour) in zip(streams.items(), markers, strict=False):
            if value is None:
                continue
            low = min(low, value)
            ax.plot(
                [100.0],
                [100 * value],
                marker,
                color=colour,
                markersize=7,
                markeredgecolor="black",
                markeredgewidth=0.5,
                label=f"{label} (all frames): {100 * value:.1f}%",
                zorder=6,
            )
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("acceptance (% of frames kept)")
        ax.set_ylabel("accuracy on kept frames (%)")
        ax.set_xlim(0, 102)
        ax.set_ylim(max(0.0, 100 * low - 5), 100.5)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    fig.suptitle(
        f"Accuracy against acceptance as the threshold sweeps\n(dots: threshold {threshold:g})",
        fontsize=11,
    )
    _save(fig, path)


def plot_confusion(
    path: Path,
    title: str,
    rooms: Sequence[str],
    matrices: Sequence[tuple[str, NDArray[np.int64]]],
) -> None:
    """Confusion matrices (rows: true room, a last row for rooms the model does not know;
    columns: decided room, a last column for no decision), coloured by row share, with
    the counts written in. Empty extra rows and columns are left out."""
    from matplotlib.figure import Figure

    n = len(matrices)
    r = len(rooms)
    unknown_row = any(m[r].sum() > 0 for _, m in matrices)
    none_col = any(m[:, r].sum() > 0 for _, m in matrices)
    row_names = [*rooms, *(["other"] if unknown_row else [])]
    col_names = [*rooms, *(["none"] if none_col else [])]
    size = 1.0 + 0.55 * max(len(row_names), 4)
    fig = Figure(figsize=(size * n + 0.8, size + 0.6), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    image = None
    for ax, (label, full) in zip(axes, matrices, strict=True):
        m = full[: len(row_names), : len(col_names)]
        if not none_col:
            m = full[: len(row_names), :r]
        totals = m.sum(axis=1, keepdims=True)
        share = np.divide(m, totals, out=np.zeros(m.shape), where=totals > 0)
        image = ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
        correct = int(np.trace(m[:r, :r]))
        frames = int(m.sum())
        ax.set_title(
            f"{label}: {100 * correct / max(frames, 1):.1f}% of {frames} frames right",
            fontsize=10,
        )
        ax.set_xticks(range(len(col_names)), col_names, rotation=45, ha="right", fontsize=8)
        ax.set_yticks(range(len(row_names)), row_names, fontsize=8)
        ax.set_xlabel("decided room")
        ax.set_ylabel("true room")
        for i in range(m.shape[0]):
            for j in range(m.shape[1]):
                ax.text(
                    j,
                    i,
                    str(int(m[i, j])),
                    ha="center",
                    va="center",
                    fontsize=8,
                    color="white" if share[i, j] > 0.6 else "black",
                )
    if image is not None:
        fig.colorbar(image, ax=list(axes), shrink=0.8, label="share of the true room's frames")
    fig.suptitle(title, fontsize=11)
    _save(fig, path)


def _bands(
    ax: Any, t: NDArray[np.float64], decisions: NDArray[np.int64], y: float, step: float
) -> None:
    """One horizontal band of coloured runs of equal decisions at height ``y``."""
    start = 0
    n = len(t)
    for i in range(1, n + 1):
        if i == n or decisions[i] != decisions[start] or t[i] - t[i - 1] > 5 * step:
            end = t[i - 1] + step
            d = int(decisions[start])
            colour = _NONE if d < 0 else room_colour(d)
            ax.broken_barh([(t[start], end - t[start])], (y - 0.4, 0.8), color=colour)
            start = i


def plot_timeline(
    path: Path,
    title: str,
    rooms: Sequence[str],
    timeline: Mapping[str, Any],
    threshold: float,
    lag: float,
) -> None:
    """Thesis Fig. 5.8 for one drive: the posterior of each room over time, then one band
    per decision stream (grey: rejected), the truth at the bottom."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    t = np.asarray(timeline["t"], dtype=np.float64)
    r = len(rooms)
    posterior = np.array(
        [p if p is not None else [np.nan] * r for p in timeline["posterior"]], dtype=np.float64
    ).reshape(len(t), r)
    step = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    streams = [
        ("no thr.", "per_frame"),
        (f"{threshold:g} thr.", "accepted"),
        ("filtered", "filtered"),
        (f"{lag:g} s lag", "lagged"),
        ("smoothed", "smoothed"),
        ("truth", "truth"),
    ]
    fig = Figure(figsize=(11, 5.2), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [1.25, 1.0]})
    # no line across a gap in the log (more than 5 frame intervals without frames)
    gaps = np.flatnonzero(np.diff(t) > 5 * step) + 1
    t_drawn = np.insert(t, gaps, np.nan)
    for k, room in enumerate(rooms):
        y_drawn = np.insert(posterior[:, k], gaps, np.nan)
        top.plot(t_drawn, y_drawn, color=room_colour(k), linewidth=1.0, label=room)
    top.axhline(threshold, color="#555555", linestyle="--", linewidth=0.8)
    top.text(
        t[-1] if len(t) else 0,
        threshold + 0.01,
        f"{threshold:g}",
        ha="right",
        va="bottom",
        fontsize=8,
    )
    top.set_ylim(-0.02, 1.02)
    top.set_ylabel("p(room | image)")
    top.grid(True, alpha=0.3)
    for row, (_label, key) in enumerate(streams):
        y = len(streams) - 1 - row
        decisions = np.asarray(timeline[key], dtype=np.int64)
        if key == "truth":
            decisions = np.where(np.asarray(timeline["labelled"]) > 0, decisions, -1)
        _bands(bottom, t, decisions, y, step)
    bottom.set_yticks(range(len(streams)), [s[0] for s in reversed(streams)], fontsize=9)
    bottom.set_ylim(-0.6, len(streams) - 0.4)
    bottom.set_xlabel("time since the drive's first frame (s)")
    handles = [Patch(color=room_colour(k), label=room) for k, room in enumerate(rooms)]
    handles.append(Patch(color=_NONE, label="rejected / unknown"))
    bottom.legend(
        handles=handles, fontsize=8, ncol=len(handles), loc="upper left", bbox_to_anchor=(0, -0.25)
    )
    if len(t):
        bottom.set_xlim(t[0], t[-1] + step)
    fig.suptitle(title, fontsize=11)
    _save(fig, path)
