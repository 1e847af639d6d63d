"""Where a Rerun recording goes, opened and closed: :class:`RerunStream`, a
:class:`rerun.RecordingStream` (never the global one) to an ``.rrd`` file, a viewer it
spawns, or a running viewer by URL (:class:`~.outputs.RerunOutputs`, checked when the
stream is made, before any frame).

The ``.rrd`` is atomic: a temporary file renamed into place after ``disconnect`` wrote its
footer; Rerun writes it through :mod:`.rrdpipe`, so that a full disk is one line naming the
file (where there is no ``/proc``, the recording is buffered in memory and written at the
end). Rerun's own ``log_time``/``log_tick`` are off, and the recording id is derived from
the inputs (:func:`recording_id`), so the same replay gives the same data.
"""

from __future__ import annotations

import hashlib
import json
from contextlib import ExitStack
from pathlib import Path
from typing import IO, Any

import rerun as rr

from streamplace.atomic import atomic_file
from streamplace.errors import UsageError
from streamplace.replay.frames import ReplayInfo
from streamplace.viewer.blueprint import blueprint
from streamplace.viewer.outputs import DEFAULT_PORT, RerunOutputs, viewer_executable
from streamplace.viewer.rrdpipe import RrdPipe

APPLICATION_ID = "streamplace"


def recording_id(info: ReplayInfo) -> str:
    """A recording id derived from the inputs (log names, model digest, settings): the
    same replay, or its ``view``, gives the same id."""
    doc = {
        "logs": [Path(p).name for p in info.logs],
        "model": info.model_sha256,
        "rooms": list(info.rooms),
        "settings": info.settings,
    }
    digest = hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()
    return f"streamplace-{digest[:32]}"


class RerunStream:
    """The recording stream of one replay to ``outputs``. Use as a context manager: the
    ``.rrd`` appears only when the block exits normally after :meth:`close`."""

    def __init__(self, outputs: RerunOutputs) -> None:
        if not outputs.any:
            raise UsageError(
                "give a Rerun output: {rrd} FILE, {spawn} or {connect} URL",
                "rrd",
                "spawn",
                "connect",
            )
        outputs.check()
        self.outputs = outputs
        self._stack = ExitStack()
        self._file: IO[bytes] | None = None
        self._buffer: Any = None
        self._pipe: RrdPipe | None = None
        self._rec: rr.RecordingStream | None = None
        self._closed = False

    @property
    def live(self) -> bool:
        """A viewer watches the replay as it goes (it gets every frame at once)."""
        return self.outputs.spawn or self.outputs.connect is not None

    def __enter__(self) -> RerunStream:
        if self.outputs.rrd is not None:
            self._file = self._stack.enter_context(atomic_file(self.outputs.rrd))
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.close()
        finally:
            self._stack.__exit__(*exc)  # type: ignore[arg-type]

    def open(self, info: ReplayInfo) -> rr.RecordingStream:
        """The stream of the replay ``info`` describes, connected to every output (a viewer
        watching gets the layout now; a file only at the end, with the map framed)."""
        rec = rr.RecordingStream(
            APPLICATION_ID, recording_id=recording_id(info), send_properties=False
        )
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        sinks: list[Any] = []
        if self._file is not None:
            if Path("/proc/self/fd").is_dir():  # into the temporary file through a pipe
                assert self.outputs.rrd is not None
                self._pipe = RrdPipe(self._file, self.outputs.rrd)
                sinks.append(rr.FileSink(self._pipe.sink_path))
            else:  # elsewhere: buffer in memory, written at the end
                self._buffer = rr.binary_stream(recording=rec)
        if self.outputs.spawn:
            exe = viewer_executable()
            rr.spawn(port=DEFAULT_PORT, connect=False, executable_path=exe, recording=rec)
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"))
        if self.outputs.connect is not None:
            sinks.append(rr.GrpcSink(self.outputs.connect))
        live = blueprint(info.rooms) if self.live else None
        if self._buffer is None:
            rec.set_sinks(*sinks, default_blueprint=live)
        elif sinks:
            raise UsageError(
                "{rrd} with a viewer needs /proc on this system; use one output", "rrd"
            )
        self._rec = rec
        return rec

    def check(self) -> None:
        """Raise what writing the ``.rrd`` met so far (a full disk stops the replay at once)."""
        if self._pipe is not None:
            self._pipe.check()

    def close(self) -> None:
        """Disconnect: writes the file's footer and flushes a viewer connection."""
        if self._closed:
            return
        self._closed = True
        if self._rec is not None:
            self._rec.flush()
            self._rec.disconnect()
            if self._pipe is not None:  # a failed write of the .rrd raises here
                self._pipe.close()
            if self._buffer is not None and self._file is not None:
                data = self._buffer.read(flush=True)
                if data:
                    self._file.write(data)
