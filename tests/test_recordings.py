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


GOLDENS = sorted(RECORDINGS.glob("*.golden.json"))


def test_there_are_regression_clips_within_budget() -> None:
    clips = [g.with_name(g.name.removesuffix(".golden.json") + ".mcap") for g in GOLDENS]
    assert len(clips) >= 4 and all(c.is_file() for c in clips)
    assert sum(c.stat().st_size for c in clips) < 10e6
    assert all(len(json.loads(g.read_text())["frames"]) <= 200 for g in GOLDENS)


@pytest.mark.parametrize("golden", GOLDENS, ids=lambda p: p.name.removesuffix(".golden.json"))
def test_regression_clip_replays_as_its_golden(golden: Path, capsys) -> None:
    from streamplace.cli import run_check

    clip = golden.with_name(golden.name.removesuffix(".golden.json") + ".mcap")
    code = run_check(clip, RECORDINGS / "model.safetensors", golden)
    assert code == 0, capsys.readouterr().err
