"""How commands talk to a person: the one place that turns errors into exit codes."""

from __future__ import annotations

from collections.abc import Callable

import click

from streamplace.errors import StreamplaceError


def guarded(fn: Callable[[], int]) -> int:
    """Run ``fn``; a StreamplaceError becomes ``streamplace: <message>`` on stderr and its
    exit code, an interrupt exit code 130. Never a traceback for a user's mistake."""
    try:
        return fn()
    except StreamplaceError as exc:
        click.echo(f"streamplace: {exc}", err=True)
        return exc.exit_code
    except KeyboardInterrupt:
        click.echo("streamplace: interrupted; nothing was written at the target", err=True)
        return 130
