"""How commands talk to a person: the one place that turns errors into exit codes.

:func:`guarded` runs a command's body and makes sure that whatever happens, the person sees
at most one ``streamplace: ...`` line per problem and never a traceback:

- a :class:`~streamplace.errors.StreamplaceError` is its message and its exit code;
- an OSError that escaped the library (a full disk, a read-only folder) is one line, 1;
- SIGINT, SIGTERM and SIGHUP stop the body by an exception, so every temporary file and
  folder is removed on the way out, then exit 128 + the signal's number (130 for Ctrl-C);
- a :class:`~streamplace.errors.StreamplaceWarning` is one ``streamplace: note:`` line;
- text that is not valid UTF-8 (a file name's bytes, as Python's surrogate escapes) is shown
  with ``\\xNN`` escapes, and a line break in a message as a space.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Any, TextIO

import click

from streamplace.errors import StreamplaceError, StreamplaceWarning


class Terminated(BaseException):
    """Raised in the main thread when SIGTERM or SIGHUP arrives during a guarded command:
    like KeyboardInterrupt, it unwinds every ``with`` block and ``except BaseException``
    cleanup on its way out."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum

    def __str__(self) -> str:
        return signal.Signals(self.signum).name


_SIGNALS = tuple(s for s in (signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)


def printable(text: str) -> str:
    """``text`` on one line, safe to print: surrogate escapes (bytes of a name that is not
    UTF-8) become ``\\xNN``, other unencodable characters backslash escapes, line breaks
    spaces."""
    out = []
    for ch in text:
        code = ord(ch)
        if 0xDC80 <= code <= 0xDCFF:
            out.append(f"\\x{code - 0xDC00:02x}")
        elif 0xD800 <= code <= 0xDFFF:
            out.append(f"\\u{code:04x}")
        else:
            out.append(ch)
    return " ".join("".join(out).splitlines())


def say(message: str) -> None:
    """One ``streamplace: <message>`` line on stderr."""
    _echo(f"streamplace: {printable(message)}", sys.stderr)


def _echo(line: str, stream: TextIO) -> None:
    encoding = getattr(stream, "encoding", None) or "utf-8"
    safe = line.encode(encoding, "backslashreplace").decode(encoding, "replace")
    click.echo(safe, file=stream)


def guarded(fn: Callable[[], int], command: click.Command | None = None) -> int:
    """Run ``fn``; a StreamplaceError becomes ``streamplace: <message>`` on stderr and its
    exit code, an interrupt or a terminating signal 128 + its number (130 for Ctrl-C).
    Never a traceback for a user's mistake. The fields an error names are written as the
    flags of ``command`` (a ``run_*`` function's own command, so that calling it directly
    says what its command line says), else of the command running."""
    from streamplace import atomic  # ground floor, imported late: atomic imports errors only

    try:
        with _signals_raise(), _warnings_said(command):
            return fn()
    except StreamplaceError as exc:
        say(exc.named(lambda field: flag(field, command)))
        return exc.exit_code
    except KeyboardInterrupt:
        say("interrupted; nothing was written at the target")
        return 130
    except Terminated as exc:
        say(f"stopped by {exc}; nothing was written at the target")
        return 128 + exc.signum
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename is not None else ""
        say(f"{where}{exc.strerror or type(exc).__name__}")
        return 1
    except RecursionError:
        say("the input is nested too deeply to read")
        return 1
    except MemoryError:
        say("out of memory (an input or setting asks for more than this machine has)")
        return 1
    finally:
        atomic.release()


def flag(field: str, command: click.Command | None = None) -> str:
    """How the user of ``command`` (None: of the command running) names setting ``field``:
    the option of that name (its long spelling, e.g. ``rooms_out`` -> ``--rooms-out``,
    ``as_json`` -> ``--json``), or the argument (``LOGS``); outside a command, or for a
    field no option sets, the field's own name. The one place where the library's field
    names become flags."""
    if command is None:
        ctx = click.get_current_context(silent=True)
        command = ctx.command if ctx is not None else None
    for param in command.params if command is not None else ():
        if param.name != field:
            continue
        if isinstance(param, click.Argument):
            return param.human_readable_name
        shown = [o for o in param.opts if o not in getattr(param, "hidden_aliases", ())]
        return max(shown, key=len) if shown else field
    return field


@contextlib.contextmanager
def _signals_raise() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Terminated` in the main thread while inside."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        for s in _SIGNALS:  # once unwinding has started, a second signal must not cut it
            signal.signal(s, signal.SIG_IGN)
        raise Terminated(signum)

    previous = {s: signal.signal(s, handler) for s in _SIGNALS}
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)


@contextlib.contextmanager
def _warnings_said(command: click.Command | None = None) -> Iterator[None]:
    """Each distinct StreamplaceWarning is said once, as one line, as it happens, the fields
    it names written as the flags of ``command`` (as :func:`guarded` writes an error's)."""
    seen: set[str] = set()
    original = warnings.showwarning

    def show(message: Warning | str, category: type[Warning], *args: Any, **kwargs: Any) -> None:
        if not issubclass(category, StreamplaceWarning):
            original(message, category, *args, **kwargs)
            return
        if isinstance(message, StreamplaceWarning):
            text = message.named(lambda field: flag(field, command))
        else:
            text = str(message)
        if text not in seen:
            seen.add(text)
            say(f"note: {text}")

    with warnings.catch_warnings():
        warnings.simplefilter("always", StreamplaceWarning)
        warnings.showwarning = show
        yield
