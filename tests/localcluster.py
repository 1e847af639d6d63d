"""A Dask LocalCluster for the tests that run work on a cluster: worker processes that bind
and advertise 127.0.0.1 only, no dashboard, one thread each unless told."""

from __future__ import annotations

from typing import Any

import pytest


def local_cluster(workers: int = 2, threads: int = 1) -> Any:
    """A ``distributed.LocalCluster`` of ``workers`` processes (use it as a context
    manager); the test is skipped without ``distributed``."""
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=workers,
        threads_per_worker=threads,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    )
    assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
    return cluster
