"""The results log of a replay: one MCAP file, JSON messages aligned to the input's
``log_time``, so that any MCAP tool lines them up with the camera frames.

=====================  ==========================================================
topic                  content (JSON, schema ``streamplace.<Name>``)
=====================  ==========================================================
``/place/posterior``   ``frame``, ``log``, ``log_index``, ``sequence``, ``posterior``
                       (list, model room order; null for a skipped frame)
``/place/decision``    ``frame``, ``decision``, ``accepted``, ``accepted_decision``,
                       ``truth`` (null without a label), ``skipped`` (reason or null)
``/place/belief``      ``frame``, ``belief``, ``decision``: the Bayes filter
``/place/lagged``      ``frame``, ``belief``, ``decision``: the fixed-lag smoother
``/place/smoothed``    ``frame``, ``belief``, ``decision``, ``viterbi`` (with ``--smooth``)
=====================  ==========================================================

Room indices refer to the ``rooms`` of the ``streamplace.results`` metadata record, which
also names the input logs, the model file's SHA-256 and the filter settings; -1 is no room.
Each message's MCAP ``sequence`` is the replay frame index. The file is written to a
temporary file and renamed into place when complete; the same replay gives the same bytes.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType, Writer
from numpy.typing import NDArray

from streamplace import __version__
from streamplace.atomic import atomic_file, check_output
from streamplace.replay.frames import FrameResult, LaggedResult, ReplayInfo, SmoothedResult

RESULTS_METADATA = "streamplace.results"
#: The replay's summary figures (JSON, in ``json``), written when the replay finished.
SUMMARY_METADATA = "streamplace.summary"
TOPICS = {
    "/place/posterior": "Posterior",
    "/place/decision": "Decision",
    "/place/belief": "Belief",
    "/place/lagged": "Lagged",
    "/place/smoothed": "Smoothed",
}
_CHUNK_SIZE = 256 * 1024
#: Every message's JSON: compact, keys sorted. Built once (``json.dumps`` with these
#: options builds a new encoder for every call).
_ENCODER = json.JSONEncoder(separators=(",", ":"), sort_keys=True)


def _schema(name: str) -> bytes:
    return json.dumps(
        {
            "title": f"streamplace.{name}",
            "type": "object",
            "properties": {"frame": {"type": "integer"}},
        }
    ).encode()


def _floats(values: NDArray[np.float64]) -> list[float]:
    return [round(v, 9) for v in values.tolist()]


class ResultsWriter:
    """A sink writing the results log. Use as a context manager; the file appears at
    ``path`` only when the replay finished."""

    def __init__(self, path: Path, *, force: bool = False) -> None:
        self.path = Path(path)
        check_output(self.path, force=force)
        self._stack = ExitStack()
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}

    def __enter__(self) -> ResultsWriter:
        stream: IO[bytes] = self._stack.enter_context(atomic_file(self.path))
        self._writer = Writer(stream, chunk_size=_CHUNK_SIZE, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"streamplace {__version__}")
        for topic, name in TOPICS.items():
            schema = self._writer.register_schema(
                name=f"streamplace.{name}", encoding="jsonschema", data=_schema(name)
            )
            self._channels[topic] = self._writer.register_channel(topic, "json", schema)
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if exc[0] is None and self._writer is not None:
                self._writer.finish()  # type: ignore[no-untyped-call]
        finally:
            self._stack.__exit__(*exc)  # type: ignore[arg-type]

    def _add(self, topic: str, time_ns: int, frame: int, doc: dict[str, object]) -> None:
        assert self._writer is not None, "use ResultsWriter as a context manager"
        data = _ENCODER.encode(doc).encode()
        self._writer.add_message(self._channels[topic], time_ns, data, time_ns, frame)

    # ---------------------------------------------------------------- the Sink protocol

    def start(self, info: ReplayInfo) -> None:
        assert self._writer is not None, "use ResultsWriter as a context manager"
        self._writer.add_metadata(
            RESULTS_METADATA,
            {
                "format": "streamplace-results",
                "format_version": "1",
                "logs": json.dumps(list(info.logs)),
                "rooms": json.dumps(list(info.rooms)),
                "model_sha256": info.model_sha256,
                "settings": json.dumps(info.settings, sort_keys=True),
            },
        )

    def frame(self, r: FrameResult) -> None:
        post = None if r.posterior is None else _floats(r.posterior)
        self._add(
            "/place/posterior",
            r.log_time_ns,
            r.frame,
            {
                "frame": r.frame,
                "log": r.log,
                "log_index": r.log_index,
                "sequence": r.sequence,
                "posterior": post,
            },
        )
        self._add(
            "/place/decision",
            r.log_time_ns,
            r.frame,
            {
                "frame": r.frame,
                "decision": r.decision,
                "accepted": r.accepted,
                "accepted_decision": r.accepted_decision,
                "truth": r.truth,
                "skipped": r.skipped,
            },
        )
        self._add(
            "/place/belief",
            r.log_time_ns,
            r.frame,
            {"frame": r.frame, "belief": _floats(r.belief), "decision": r.filtered},
        )

    def lagged(self, r: LaggedResult) -> None:
        self._add(
            "/place/lagged",
            r.log_time_ns,
            r.frame,
            {"frame": r.frame, "belief": _floats(r.belief), "decision": r.decision},
        )

    def smoothed(self, r: SmoothedResult) -> None:
        rows: Iterator[tuple[Any, ...]] = zip(
            r.indices.tolist(),
            r.log_times_ns.tolist(),
            r.beliefs,
            r.decisions.tolist(),
            r.viterbi.tolist(),
            strict=True,
        )
        for frame, time_ns, belief, decision, path in rows:
            self._add(
                "/place/smoothed",
                time_ns,
                frame,
                {"frame": frame, "belief": _floats(belief), "decision": decision, "viterbi": path},
            )

    def finish(self, summary: dict[str, object]) -> None:
        assert self._writer is not None
        self._writer.add_metadata(SUMMARY_METADATA, {"json": json.dumps(summary, sort_keys=True)})
