"""The ``streamplace`` command: every subcommand, in one place.

Each subcommand is a thin click wrapper: its options make one typed request (a frozen
dataclass whose fields are the options, ``TrainRequest``...), and a ``run_*(request)``
function calls one library function (which raises a
:class:`~streamplace.errors.StreamplaceError` on bad input and returns a report), prints the
report, and returns an exit code (:mod:`.request` says how the three layers meet); the
``run_*`` functions are tested directly. :func:`streamplace.console.guarded` is the one
place where errors become a line on stderr (``streamplace: <file>: <what is wrong>``, each
field an error names written as its flag) and an exit code, never a traceback.
Process-wide settings (torch's threads and flush-to-zero) are made once, in the callback of
the commands that use torch (:func:`streamplace.cli.process.setup_torch`).

One module per stage of the data flow, each with its commands:

- :mod:`.twin`: ``render`` (:func:`run_render`), twin sequences in the COLD layout, and
  ``export`` (:func:`run_export`), a sequence folder as a ROS recording;
- :mod:`.logs`: ``pack`` (:func:`run_pack`) and ``info`` (:func:`run_info`), MCAP logs;
- :mod:`.classifier`: ``train`` (:func:`run_train`) and ``filters`` (:func:`run_filters`);
- :mod:`.replay`: ``replay`` (:func:`run_replay_command`), the classifier and the filter;
- :mod:`.check`: ``check`` (:func:`run_check`), a results log against its golden;
- :mod:`.view`: ``view`` (:func:`run_view`), a results log in Rerun;
- :mod:`.evaluate`: ``evaluate`` (:func:`run_evaluate`), the thesis protocol;
- :mod:`.demo`: ``demo`` (:func:`run_demo_command`), the whole pipeline on the embedded
  default.

Beside them, :mod:`.options` (the shared click options) and :mod:`.process` (torch's
process-wide settings).
"""

from __future__ import annotations

import sys
from typing import Any

try:  # Ctrl-C while the imports run (about a second): exit 130 quietly, no traceback
    import click

    from streamplace import __version__
    from streamplace.cli.check import CheckRequest, check_command, run_check
    from streamplace.cli.classifier import (
        FiltersRequest,
        TrainRequest,
        filters_command,
        run_filters,
        run_train,
        train_command,
    )
    from streamplace.cli.demo import DemoRequest, demo_command, run_demo_command
    from streamplace.cli.evaluate import EvaluateRequest, evaluate_command, run_evaluate
    from streamplace.cli.logs import (
        InfoRequest,
        PackRequest,
        info_command,
        pack_command,
        run_info,
        run_pack,
    )
    from streamplace.cli.replay import ReplayRequest, replay_command, run_replay_command
    from streamplace.cli.twin import (
        ExportRequest,
        export_command,
        render_command,
        run_export,
        run_render,
    )
    from streamplace.cli.view import ViewRequest, run_view, view_command
    from streamplace.twin.request import RenderRequest
except KeyboardInterrupt:
    sys.exit(130)

__all__ = [
    "CheckRequest",
    "DemoRequest",
    "EvaluateRequest",
    "ExportRequest",
    "FiltersRequest",
    "InfoRequest",
    "PackRequest",
    "RenderRequest",
    "ReplayRequest",
    "TrainRequest",
    "ViewRequest",
    "check_command",
    "demo_command",
    "evaluate_command",
    "export_command",
    "filters_command",
    "info_command",
    "main",
    "pack_command",
    "render_command",
    "replay_command",
    "run_check",
    "run_demo_command",
    "run_evaluate",
    "run_export",
    "run_filters",
    "run_info",
    "run_pack",
    "run_render",
    "run_replay_command",
    "run_train",
    "run_view",
    "train_command",
    "view_command",
]


class _Group(click.Group):
    """The command group; Ctrl-C outside a command's guarded body (while a command imports
    its libraries, say) exits 130 quietly, as inside it, not click's "Aborted!" and 1."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            ctx.exit(130)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="streamplace")
def main() -> None:
    """Robot semantic place recognition on logged image streams (COLD, MCAP, Rerun)."""


for _command in (
    pack_command,
    info_command,
    render_command,
    export_command,
    train_command,
    filters_command,
    replay_command,
    check_command,
    view_command,
    evaluate_command,
    demo_command,
):
    main.add_command(_command)
