"""The evaluation's cache: intermediate results under ``REPORT_DIR/cache/``, named by the
SHA-256 of everything they depend on, so that a rerun after a crash or Ctrl-C resumes where
it stopped and a second run only rewrites the report.

A key is the digest of a JSON document (:func:`cache_key`): the inputs' byte digests (logs,
model files), the settings, and :func:`code_versions` (the library versions and a digest of
the source of every module whose code changes results). Entries are written atomically (a
temporary file, then a rename: :func:`streamplace.atomic.atomic_file`), so an interrupted
write leaves no entry, never a partial one.

Layout: ``cache/models/<key>.safetensors`` (a trained place model, with ``<key>.json``
saying what it was trained on), ``cache/dbn/<key>.safetensors`` (a DBN shared by the
columns of a lab, for transductive features) and ``cache/tests/<key>.json`` (the figures of
one model on one test run). The keys of the three kinds are :func:`dbn_key`,
:func:`model_key` and :func:`record_key`.
"""

from __future__ import annotations

import functools
import hashlib
import json
import platform
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import streamplace
from streamplace.atomic import atomic_file
from streamplace.errors import UsageError

#: Bump when the layout or the meaning of cache entries changes.
CACHE_FORMAT = 1

#: The parts of the package whose code changes the cached results (models and figures):
#: the readers, the classifier, the filter, the replay and the protocol itself. The report
#: writer and the plots are not among them: changing them only rewrites the report.
_RESULT_CODE = (
    "cold",
    "logs",
    "classifier",
    "temporal",
    "replay",
    "evaluate/runs.py",
    "evaluate/work.py",
    "evaluate/testing.py",
)


@functools.cache
def code_versions() -> dict[str, str]:
    """What the cached results depend on besides their inputs and settings: the versions of
    streamplace, Python, numpy, torch and scikit-learn, and the SHA-256 of the source of the
    modules listed in ``_RESULT_CODE``."""
    import sklearn
    import torch

    root = Path(streamplace.__file__).parent
    h = hashlib.sha256()
    for entry in _RESULT_CODE:
        path = root / entry
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for file in files:
            h.update(file.relative_to(root).as_posix().encode() + b"\0")
            h.update(file.read_bytes() + b"\0")
    return {
        "cache_format": str(CACHE_FORMAT),
        "streamplace": streamplace.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "sklearn": sklearn.__version__,
        "code_sha256": h.hexdigest(),
    }


def cache_key(doc: dict[str, Any]) -> str:
    """The key of a cache entry: the SHA-256 of ``doc`` (with :func:`code_versions`) as
    canonical JSON."""
    full = {**doc, "versions": code_versions()}
    text = json.dumps(full, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def dbn_key(*, runs: Sequence[tuple[str, str]], settings: Mapping[str, object]) -> str:
    """The key of a lab's shared DBN: its runs as (run, SHA-256 of the log), in run order,
    and the training settings (:func:`~streamplace.evaluate.work.task_settings`)."""
    return cache_key({"kind": "dbn", "runs": list(runs), "settings": settings})


def model_key(
    *,
    features: str,
    run: str,
    log_sha256: str,
    alone: bool,
    dbn_sha256: str | None,
    settings: Mapping[str, object],
) -> str:
    """The key of a column's model: the feature mode, the training run and its log's
    SHA-256, whether the run is all of its log, the shared DBN's SHA-256 (transductive
    features, else None) and the training settings."""
    return cache_key(
        {
            "kind": "model",
            "features": features,
            "run": run,
            "log_sha256": log_sha256,
            "alone": alone,
            "dbn_sha256": dbn_sha256,
            "settings": settings,
        }
    )


@dataclass(frozen=True)
class RunDigest:
    """A run as a cache key names it: the run and the SHA-256 of the log that holds it."""

    run: str  #: "<lab>/<sequence>"
    log_sha256: str


def record_key(
    *,
    model_sha256: str,
    frozen_sha256: str | None,
    train: RunDigest,
    test: RunDigest,
    replay: Mapping[str, object],
    baselines: Mapping[str, object],
    block: tuple[str, str, str],
) -> str:
    """The key of one test record: the model's and the frozen-code model's SHA-256, the
    training and test runs with their logs' SHA-256, the replay settings
    (:meth:`~streamplace.replay.ReplayConfig.settings`), the baselines
    (:func:`~streamplace.evaluate.work.baseline_settings`) and the cell's block (feature
    mode, normalization, column of thesis Tables 5.1-5.2)."""
    return cache_key(
        {
            "kind": "test",
            "model_sha256": model_sha256,
            "frozen_sha256": frozen_sha256,
            "train_run": train.run,
            "train_log_sha256": train.log_sha256,
            "test_run": test.run,
            "test_log_sha256": test.log_sha256,
            "replay": replay,
            "baselines": baselines,
            "block": list(block),
        }
    )


def json_bytes(doc: object) -> bytes:
    """``doc`` as the cache's JSON: indented, keys sorted, no NaN."""
    return (json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n").encode()


def write_json(path: Path, doc: object) -> None:
    """Write ``doc`` as JSON, atomically."""
    with atomic_file(path) as stream:
        stream.write(json_bytes(doc))


def read_json(path: Path) -> Any | None:
    """The JSON document at ``path``; None when there is none or it cannot be read (an
    entry that cannot be read is recomputed, never trusted)."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def prepare(report_dir: Path) -> Path:
    """Make ``report_dir`` and its cache folders; :class:`UsageError` when it cannot be made
    or written to. Returns the cache folder."""
    cache = Path(report_dir) / "cache"
    try:
        for sub in ("models", "dbn", "tests"):
            (cache / sub).mkdir(parents=True, exist_ok=True)
        probe = cache / ".write-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise UsageError(
            f"{report_dir}: cannot write the report here: {exc.strerror or exc}"
        ) from None
    return cache
