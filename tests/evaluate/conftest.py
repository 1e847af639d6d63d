"""Fixtures of the evaluate tests (helpers live in evallab.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from evallab import write_lab


@pytest.fixture(scope="session")
def lab_logs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Three runs of one lab (cloudy1, cloudy2, night1), one log each."""
    return write_lab(tmp_path_factory.mktemp("evallab"))
