"""The figures of a replay: accuracy of each decision stream, acceptance, per-room recall,
the confusion matrix, room changes per 100 frames (how much each stream flickers) and the
delay at true room changes (how far each stream trails the truth).

Streams: ``per_frame`` (argmax of the posterior, thesis Table 5.1 without threshold),
``accepted`` (only frames whose max posterior reaches the threshold, §5.5), ``filtered``
(the Bayes filter, eq. 2.7), ``lagged`` (fixed-lag smoothing), ``smoothed``
(forward-backward) and ``viterbi``, each against the truth. Accuracy counts every labelled
frame (a room the model does not know is always wrong, in every stream, even where no
decision was made) except for ``accepted``, which counts the accepted ones; a skipped frame
is wrong per frame.

Delay at room changes: for each change of the true room between two consecutive labelled
frames of a drive, at frame t into a room r the model knows, the message time from t to
the first frame at which the stream decides r while the truth still says r. A change the
stream never follows before the truth moves on (or a frame goes unlabelled) is *missed*.
Changes into rooms the model does not know, and across unlabelled frames, are not counted
(so ``changes`` may be fewer than the truth's room changes). ``delay_at_room_changes``
gives, for every stream but ``accepted``, the number of changes, the missed ones and the
median delay in seconds of the others (None without any). The delay is on the timeline of
the frames answered: a fixed-lag answer is only known ``lag`` seconds after its frame, and
a smoothed one at the end of the drive. A filter that
rides out runs of wrong frames trails true changes: the two are one trade (Shkurti 2013
sec. 2.2: a causal filter cannot tell them apart before the run ends).

Error runs: a run is a maximal stretch of consecutive labelled frames of one drive that a
stream gets wrong (an unlabelled frame ends it). ``error_runs`` gives, for every stream but
``accepted``, the errors, the runs, their mean length in frames and the share of the errors
that lie in runs of :data:`LONG_RUN` frames or more. A Bayes filter that takes frames as
independent evidence (thesis eq. 2.7) is misled by long runs, not by scattered errors.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from streamplace.replay.frames import (
    UNKNOWN,
    FrameResult,
    LaggedResult,
    ReplayInfo,
    SmoothedResult,
)

#: An error run this long or longer counts as long in ``error_runs``.
LONG_RUN = 5

STREAMS = ("per_frame", "accepted", "filtered", "lagged", "smoothed", "viterbi")


class Summary:
    """A sink that keeps one small int per frame and stream, and computes the figures."""

    def __init__(self) -> None:
        self.rooms: tuple[str, ...] = ()
        self.truth: list[int | None] = []
        self.indices: list[int] = []  #: the replay frame index of each frame kept
        self.drive: list[tuple[int, str]] = []  #: (log, sequence) of each frame kept
        self.times_ns: list[int] = []
        self.skipped = 0
        self.streams: dict[str, dict[int, int]] = {s: {} for s in STREAMS}

    # ---------------------------------------------------------------- the Sink protocol

    def start(self, info: ReplayInfo) -> None:
        self.rooms = info.rooms

    def frame(self, result: FrameResult) -> None:
        self.truth.append(result.truth)
        self.indices.append(result.frame)
        self.drive.append((result.log, result.sequence))
        self.times_ns.append(result.log_time_ns)
        self.skipped += result.skipped is not None
        self.streams["per_frame"][result.frame] = result.decision
        self.streams["accepted"][result.frame] = result.accepted_decision
        self.streams["filtered"][result.frame] = result.filtered

    def lagged(self, result: LaggedResult) -> None:
        self.streams["lagged"][result.frame] = result.decision

    def smoothed(self, result: SmoothedResult) -> None:
        indices = result.indices.tolist()
        self.streams["smoothed"].update(zip(indices, result.decisions.tolist(), strict=True))
        self.streams["viterbi"].update(zip(indices, result.viterbi.tolist(), strict=True))

    def finish(self, summary: dict[str, object]) -> None:
        pass  # the figures are this sink's own

    # ---------------------------------------------------------------- the figures

    def decisions(self, stream: str) -> NDArray[np.int64]:
        got = self.streams[stream]
        return np.array([got.get(i, UNKNOWN) for i in self.indices], dtype=np.int64)

    def figures(self) -> dict[str, object]:
        """The summary as JSON values (see the module docstring)."""
        n = len(self.truth)
        labelled = np.array([t is not None for t in self.truth], dtype=bool)
        truth = np.array([UNKNOWN if t is None else t for t in self.truth], dtype=np.int64)
        ids: dict[tuple[int, str], int] = {}
        drive = np.array([ids.setdefault(key, len(ids)) for key in self.drive], dtype=np.int64)
        decided = {s: self.decisions(s) for s in STREAMS if self.streams[s]}
        out: dict[str, object] = {
            "frames": n,
            "labelled": int(labelled.sum()),
            "skipped": self.skipped,
            "rooms": list(self.rooms),
        }
        changes: dict[str, float | None] = {"truth": _changes(truth, drive, labelled)}
        accuracy: dict[str, float | None] = {}
        for stream, d in decided.items():
            changes[stream] = _changes(d, drive, np.ones(n, dtype=bool))
            if not labelled.any():
                continue
            right = (d == truth) & (truth != UNKNOWN)
            if stream == "accepted":
                kept = labelled & (d != UNKNOWN)
                out["acceptance"] = float(kept.sum() / labelled.sum())
                accuracy[stream] = float(right[kept].mean()) if kept.any() else None
            else:
                accuracy[stream] = float(right[labelled].mean())
        if labelled.any():
            out["accuracy"] = accuracy
            out["recall"] = {
                stream: _recall(decided[stream], truth, labelled, self.rooms)
                for stream in ("per_frame", "filtered")
            }
            out["confusion"] = {
                stream: _confusion(decided[stream], truth, labelled, len(self.rooms))
                for stream in ("per_frame", "filtered")
            }
        out["room_changes_per_100_frames"] = changes
        if labelled.any():
            out["delay_at_room_changes"] = {
                stream: _delays(d, truth, labelled, drive, self.times_ns)
                for stream, d in decided.items()
                if stream != "accepted"
            }
            out["error_runs"] = {
                stream: error_runs(d, truth, labelled, drive)
                for stream, d in decided.items()
                if stream != "accepted"
            }
        return out


def error_runs(
    d: NDArray[np.int64],
    truth: NDArray[np.int64],
    labelled: NDArray[np.bool_],
    drive: NDArray[np.int64],
) -> dict[str, float | int | None]:
    """How the errors of ``d`` fall into runs (see the module docstring)."""
    wrong = labelled & ((d != truth) | (truth == UNKNOWN))
    lengths: list[int] = []
    length = 0
    for t in range(len(d)):
        if wrong[t] and (length == 0 or drive[t] == drive[t - 1]):
            length += 1
            continue
        if length:
            lengths.append(length)
        length = 1 if wrong[t] else 0
    if length:
        lengths.append(length)
    errors = sum(lengths)
    return {
        "errors": errors,
        "runs": len(lengths),
        "mean_length": float(np.mean(lengths)) if lengths else None,
        "share_in_long_runs": (
            float(sum(n for n in lengths if n >= LONG_RUN) / errors) if errors else None
        ),
    }


def _changes(
    d: NDArray[np.int64], drive: NDArray[np.int64], keep: NDArray[np.bool_]
) -> float | None:
    """Decision changes per 100 frames, within drives (``drive``: one id per drive), between
    consecutive frames of those in ``keep``."""
    kept = np.flatnonzero(keep)
    if kept.size == 0:
        return None
    earlier, later = kept[:-1], kept[1:]
    count = int(np.count_nonzero((drive[later] == drive[earlier]) & (d[later] != d[earlier])))
    return 100.0 * count / kept.size


def _delays(
    d: NDArray[np.int64],
    truth: NDArray[np.int64],
    labelled: NDArray[np.bool_],
    drive: NDArray[np.int64],
    times_ns: list[int],
) -> dict[str, float | int | None]:
    """How far the decisions ``d`` trail each true room change (see the module docstring)."""
    delays: list[float] = []
    missed = 0
    n = len(truth)
    for t in range(1, n):
        same_drive = drive[t] == drive[t - 1]
        if not (same_drive and labelled[t] and labelled[t - 1] and truth[t] != truth[t - 1]):
            continue
        room = int(truth[t])
        if room == UNKNOWN:
            continue
        k = t
        while k < n and drive[k] == drive[t] and labelled[k] and truth[k] == room:
            if d[k] == room:
                delays.append((times_ns[k] - times_ns[t]) / 1e9)
                break
            k += 1
        else:  # the dwell ended (another room, drive or an unlabelled frame) first
            missed += 1
    return {
        "changes": len(delays) + missed,
        "missed": missed,
        "median_s": float(np.median(delays)) if delays else None,
    }


def _recall(
    d: NDArray[np.int64],
    truth: NDArray[np.int64],
    labelled: NDArray[np.bool_],
    rooms: tuple[str, ...],
) -> dict[str, float | None]:
    out: dict[str, float | None] = {}
    for r, room in enumerate(rooms):
        mine = labelled & (truth == r)
        out[room] = float((d[mine] == r).mean()) if mine.any() else None
    return out


def _confusion(
    d: NDArray[np.int64],
    truth: NDArray[np.int64],
    labelled: NDArray[np.bool_],
    n_rooms: int,
) -> list[list[int]]:
    """Rows: true room (a last row for rooms the model does not know); columns: decided
    room (a last column for no decision)."""
    t, x = truth[labelled], d[labelled]
    cells = np.where(t != UNKNOWN, t, n_rooms) * (n_rooms + 1) + np.where(x != UNKNOWN, x, n_rooms)
    m = np.bincount(cells, minlength=(n_rooms + 1) ** 2).reshape(n_rooms + 1, n_rooms + 1)
    return [[int(v) for v in row] for row in m]


def percent(x: object) -> str:
    return f"{x:.1%}" if isinstance(x, float) and math.isfinite(x) else "-"
