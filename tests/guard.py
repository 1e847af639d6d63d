"""The suite's guard against a process left behind.

Every process the tests start inherits a mark (the environment variable
``STREAMPLACE_TEST_RUN``, one value a run). At the end of the run, a process still bearing
the mark, other than pytest itself, is one the suite left behind (a viewer or server whose
launcher was ended, a display server): the run fails, naming it, and it is ended
(:mod:`processes`). Under pytest-xdist the workers share the controller's mark, and the
controller checks once they have ended. ``conftest.py`` takes the hook from here.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator

import psutil
import pytest
from processes import alive, end

RUN_MARK = "STREAMPLACE_TEST_RUN"
# One mark a run: pytest-xdist's workers inherit the controller's and keep it.
os.environ.setdefault(RUN_MARK, uuid.uuid4().hex)


#: Helpers that multiprocessing starts once and that end with pytest itself.
_ENDS_WITH_PYTEST = ("multiprocessing.resource_tracker", "multiprocessing.forkserver")


def left_behind() -> list[psutil.Process]:
    """The processes bearing this run's mark, other than pytest and multiprocessing's own
    helpers: a child still attached would outlive the run just as an orphan does."""
    me = os.getpid()
    out = []
    for p in psutil.process_iter():
        try:
            if p.pid == me or p.environ().get(RUN_MARK) != os.environ[RUN_MARK]:
                continue
            if any(h in " ".join(p.cmdline()) for h in _ENDS_WITH_PYTEST):
                continue
            out.append(p)
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            pass
    return alive(out)


@pytest.hookimpl(wrapper=True)
def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> Iterator[None]:
    """After every other finish (pytest-xdist's ends its workers there), the run's one
    process left: a worker does not check, since a live child of another worker bears the
    same mark."""
    yield
    if hasattr(session.config, "workerinput"):
        return
    leaked = left_behind()
    if not leaked:
        return
    names = []
    for p in leaked:
        try:
            names.append(f"{p.pid} {' '.join(p.cmdline())[:120]}")
        except psutil.Error:
            names.append(str(p.pid))
    end(leaked)
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    message = f"the tests left {len(leaked)} process(es) running (now ended): " + "; ".join(names)
    if reporter is not None:
        reporter.write_sep("!", message, red=True)
    session.exitstatus = pytest.ExitCode.TESTS_FAILED
