"""The runs of some logs and the thesis's protocol over them (Hasasneh 2012 §5.2.2, after
Ullah et al. 2008).

A *run* is one COLD sequence ``seq<N>_<cond><K>``: one drive of the robot through one lab
part under one illumination condition. Runs are grouped by *environment* (the lab and its
part: COLD's parts A and B have different rooms). Per environment and per training
condition, the model is trained on that condition's first run (the lowest ``(N, K)``) and
tested on every *other* run of the environment, under every condition: one *column* of
thesis Tables 5.1-5.2.

A replay's results log (:mod:`streamplace.replay.results`) among the logs, such as the
demo's beside its recordings, is skipped with a warning; given alone, it is refused as a
results log.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from streamplace.classifier.trainingset import expand_logs
from streamplace.cold import SEQUENCE_RE
from streamplace.errors import RecordingError, UsageError
from streamplace.logs import SEQUENCE_METADATA, is_results_log, read_metadata

#: The thesis's column order of the training conditions (Tables 5.1-5.2).
CONDITION_ORDER = ("cloudy", "night", "sunny")


@dataclass(frozen=True)
class Run:
    """One robot run (a COLD sequence) and the log that holds it."""

    key: str  #: "<lab>/<sequence>", as the frames' ``sequence`` field spells it
    lab: str  #: e.g. "saarbruecken", "twin3"
    part: str  #: the lab part ("A", "B"), "" when the log does not say
    condition: str  #: cloudy, night or sunny
    number: int  #: N of seq<N>_...: the path the robot drove
    index: int  #: K of <cond>K: which run of that path under that condition
    log: Path  #: the log holding the run's frames
    frames: int  #: frames of the run, as the log's metadata states
    alone: bool  #: the log holds this run only

    @property
    def environment(self) -> str:
        """The lab and part, e.g. "saarbruecken-A": one building, one label set."""
        return f"{self.lab}-{self.part}" if self.part else self.lab

    @property
    def order(self) -> tuple[int, int]:
        """The run's place among its condition's runs: the first is the training run."""
        return (self.number, self.index)


@dataclass(frozen=True)
class Column:
    """One column of the tables: an environment and its training condition (§5.2.2)."""

    environment: str
    condition: str  #: the training condition
    train: Run  #: the condition's first run
    tests: tuple[Run, ...]  #: every other run of the environment, in run order

    @property
    def label(self) -> str:
        return f"{self.environment} {self.condition}"


def condition_rank(condition: str) -> tuple[int, str]:
    return (
        CONDITION_ORDER.index(condition) if condition in CONDITION_ORDER else len(CONDITION_ORDER),
        condition,
    )


def find_runs(paths: Sequence[Path]) -> tuple[list[Run], list[str]]:
    """The runs of ``paths`` (logs, or folders of them) from their sequence metadata, in
    (environment, run order, condition) order, and warnings for sequences skipped.

    Raises :class:`UsageError` for no logs and :class:`RecordingError` for a log that
    cannot be read, holds no sequence metadata, or repeats a run of another log. A results
    log is skipped with a warning (refused when no recording is left)."""
    logs = expand_logs([Path(p) for p in paths])
    if not logs:
        raise UsageError("give at least one log to evaluate")
    runs: list[Run] = []
    warnings: list[str] = []
    seen: dict[str, Path] = {}
    results: list[Path] = []
    for log in logs:
        if not log.is_file():
            raise RecordingError(f"{log}: no such log")
        metadata = read_metadata(log)
        docs = [doc for name, doc in metadata if name == SEQUENCE_METADATA]
        if not docs and is_results_log(metadata):
            results.append(log)
            warnings.append(f"{log}: skipping a results log (a replay's output), not a recording")
            continue
        if not docs:
            raise RecordingError(f"{log}: no {SEQUENCE_METADATA} metadata; was it packed?")
        for doc in docs:
            lab, name = doc.get("lab", ""), doc.get("sequence", "")
            key = f"{lab}/{name}"
            m = SEQUENCE_RE.match(name)
            if m is None:
                warnings.append(f"{log}: skipping {key}: not a COLD sequence name seq<N>_<cond><K>")
                continue
            if key in seen:
                raise RecordingError(f"{log}: run {key} is also in {seen[key]}; give it once")
            seen[key] = log
            frames = doc.get("frames", "")
            runs.append(
                Run(
                    key=key,
                    lab=lab,
                    part=doc.get("part", ""),
                    condition=m["cond"],
                    number=int(m["num"]),
                    index=int(m["k"]),
                    log=log,
                    frames=int(frames) if frames.isdigit() else 0,
                    alone=len(docs) == 1,
                )
            )
    if results and len(results) == len(logs):
        raise RecordingError(
            f"{results[0]}: a results log (a replay's output), not a recording; give the "
            "recordings (packed logs) to evaluate"
        )
    if not runs:
        raise RecordingError(f"{logs[0]}: no COLD runs (seq<N>_<cond><K>) in the logs given")
    runs.sort(key=lambda r: (r.environment, r.order, condition_rank(r.condition)))
    return runs, warnings


def plan_columns(runs: Sequence[Run]) -> list[Column]:
    """The columns of the protocol: per environment, per training condition (thesis order),
    the condition's first run against every other run of the environment.

    Raises :class:`UsageError` for an environment with a single run: nothing to test on."""
    columns: list[Column] = []
    for env in sorted({r.environment for r in runs}):
        mine = [r for r in runs if r.environment == env]
        if len(mine) < 2:
            raise UsageError(
                f"{mine[0].log}: {env} has one run only ({mine[0].key}); the protocol trains "
                "on one run and tests on the others, so give at least two runs of each lab"
            )
        for condition in sorted({r.condition for r in mine}, key=condition_rank):
            train = min((r for r in mine if r.condition == condition), key=lambda r: r.order)
            tests = tuple(r for r in mine if r is not train)
            columns.append(Column(env, condition, train, tests))
    return columns
