"""Golden expectations of the short clips in recordings/ (made by tools/make_recordings.py)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tools"))

from make_recordings import CLIPS, golden, make  # noqa: E402

RECORDINGS = REPO / "recordings"


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_committed_clip_matches_its_golden_file(name: str) -> None:
    expected = json.loads((RECORDINGS / f"{name}.json").read_text())
    assert golden(RECORDINGS / f"{name}.mcap", CLIPS[name]) == expected


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_rendering_the_clip_again_gives_the_same_bytes(name: str, tmp_path: Path) -> None:
    expected = json.loads((RECORDINGS / f"{name}.json").read_text())
    assert make(name, CLIPS[name], tmp_path) == expected
