"""Which dynamics the frames themselves choose, against the one the labels choose, per drive
of the filter table (the drives of ``tools/filter_table.py``).

Each drive is replayed once (:func:`streamplace.replay.run_replay`, the default filter);
then the plain HMM (Hasasneh 2012 eq. 2.7) runs over its frames in batch
(:func:`streamplace.temporal.model_filter`) with the likelihood the replay uses (the model
file's fitted T, b and rejected-frame factor), under each dynamics: the learned transitions
and the uniform stays of the regimes (``REGIME_STAYS``), relaxed over time gaps and scaled
by odometry as the replay's are. For each, the filtered accuracy and the drive's log
evidence, ``sum_t log (p(y_t | y_<t) / p(y_t))``: each frame's prediction against the room
prior, both through the frame's likelihood (Shkurti 2013 sec. 2.1: the filter's
normalizer is the predictive likelihood). Every dynamics sees one likelihood, so their
evidences compare exactly. The most likely dynamics is a choice made without labels but
with the whole drive in hand (the regimes filter makes that choice online, causally); the
most accurate one is chosen with the labels, a ceiling of the family at that likelihood.

    PYTHONPATH=. python tools/filter_dynamics.py --workdir /tmp/filter-table \\
        --labs 3,5,7,11,13,17,19,23 --cold-logs /tmp/evalset/logs
"""

from __future__ import annotations

import math
import statistics
import sys
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import click
import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parent))

from filter_table import KINDS, Frames, drive_options, drives

if TYPE_CHECKING:
    from streamplace.temporal import Steps, Transitions


class Scored(NamedTuple):
    """One dynamics on one drive."""

    name: str  #: "learned" or the uniform stay
    accuracy: float  #: filtered, over the labelled frames
    log_evidence: float  #: sum over frames of log p(y_t | y_<t) / p(y_t)


def log_evidence(beliefs: NDArray[np.float64], steps: Steps, trans: Transitions) -> float:
    """``sum_t log (b_t^- . L_t) / (pi . L_t)`` over the frames with evidence of one
    segment: ``b_t^-`` the prediction from the filtered belief before (the room prior at the
    segment's start), ``L_t`` the frame's likelihood, ``pi`` the room prior."""
    total = 0.0
    for t in range(beliefs.shape[0]):
        if not steps.evidence[t]:
            continue
        predicted = trans.prior
        if t > 0:
            moved = float(steps.moved[t])
            matrix = trans.at(float(steps.dt[t]), None if math.isnan(moved) else moved)
            predicted = beliefs[t - 1] @ matrix
        lik = steps.likelihoods[t]
        total += math.log(float(predicted @ lik) / float(trans.prior @ lik))
    return total


def score(frames: Frames, model: Path) -> list[Scored]:
    """Each dynamics' :class:`Scored` on one replayed drive."""
    from streamplace.classifier.modelfile import load_model
    from streamplace.classifier.scoring import REJECT_THRESHOLD
    from streamplace.replay import ReplayConfig
    from streamplace.replay.config import transitions_for
    from streamplace.temporal import HMM, Steps, frame_likelihoods, model_filter, uniform_stay
    from streamplace.temporal.observation import REGIME_STAYS

    trans, like = transitions_for(load_model(model), ReplayConfig())
    rooms = trans.n_rooms
    observed = np.array([p is not None for p in frames.posteriors])
    post = np.array([np.full(rooms, 1.0 / rooms) if p is None else p for p in frames.posteriors])
    liks, evidence = frame_likelihoods(
        post, trans.prior, like.temperature, like.prior_exponent, REJECT_THRESHOLD,
        like.rejected_factor,
    )  # fmt: skip
    labelled = np.array([t is not None for t in frames.truth])
    truth = np.array([-2 if t is None else t for t in frames.truth])[labelled]
    starts = [i for i, new in enumerate(frames.new_drive) if new or i == 0]
    bounds = list(zip(starts, [*starts[1:], len(post)], strict=True))
    dynamics: list[tuple[str, Transitions]] = [("learned", trans)]
    for stay in REGIME_STAYS:
        uniform = uniform_stay(
            rooms, stay, prior=trans.prior, step_seconds=trans.step_seconds,
            relax_seconds=trans.relax_seconds, step_metres=trans.step_metres,
        )  # fmt: skip
        dynamics.append((str(stay), uniform))
    scored = []
    for name, tr in dynamics:
        decided, evid = [], 0.0
        for a, b in bounds:
            steps = Steps(
                liks[a:b], evidence[a:b] & observed[a:b], np.asarray(frames.gap_s[a:b]),
                np.asarray(frames.moved_m[a:b]), np.zeros((b - a, 3)),
            )  # fmt: skip
            beliefs = model_filter(HMM(), tr, steps)
            decided.append(beliefs.argmax(axis=1))
            evid += log_evidence(beliefs, steps, tr)
        accuracy = float(np.mean(np.concatenate(decided)[labelled] == truth))
        scored.append(Scored(name, accuracy, evid))
    return scored


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@drive_options
def main(workdir: Path, labs: str, cold_logs: Path | None) -> None:
    from streamplace.cli.process import setup_torch
    from streamplace.replay import ReplayConfig, run_replay

    setup_torch(1)
    gains: dict[str, list[tuple[float, float, float, bool]]] = {kind: [] for kind in KINDS}
    for drive in drives(workdir, labs, cold_logs):
        frames = Frames()
        _, figures = run_replay([drive.log], drive.model, ReplayConfig(), sinks=[frames])
        scored = score(frames, drive.model)
        accuracy = figures["accuracy"]
        assert isinstance(accuracy, dict)  # the log has labelled frames
        per_frame = accuracy["per_frame"]
        likely = max(scored, key=lambda s: s.log_evidence)
        best = max(scored, key=lambda s: s.accuracy)
        print(
            f"{drive.name}: per frame {100 * per_frame:.1f}, default filter "
            f"{100 * accuracy['filtered']:.1f} | most likely {likely.name} "
            f"{100 * likely.accuracy:.1f} | most accurate {best.name} {100 * best.accuracy:.1f}",
            flush=True,
        )
        gains[drive.kind].append(
            (
                accuracy["filtered"] - per_frame,
                likely.accuracy - per_frame,
                best.accuracy - per_frame,
                likely.name == best.name,
            )
        )
    print()
    for kind, title in KINDS.items():
        rows = gains[kind]
        if not rows:
            continue
        cells = []
        for i in range(3):
            g = [r[i] for r in rows]
            cells.append(f"{sum(x >= 0 for x in g)}/{len(g)}, {100 * statistics.mean(g):+.1f}")
        agree = sum(r[3] for r in rows)
        print(f"| {title} ({len(rows)}) | {' | '.join(cells)} | {agree}/{len(rows)} |")


if __name__ == "__main__":
    main()
