"""``check`` on hypothesis-made goldens: any field removed, retyped or out of range (NaN
and infinities included). Nothing but streamplace's own error escapes; the result is a
match, a list of changes, or one line naming the golden or the clip."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from jsonmutate import mutated
from profiles import examples
from replaylab import T0, drive, odometry

from streamplace.cli import CheckRequest, run_check
from streamplace.errors import StreamplaceError
from streamplace.evaluate.check import check
from streamplace.logs import SequenceMeta, create_log

pytestmark = pytest.mark.slow  # ~30 checks of a 12-frame clip, some replayed


@pytest.fixture(scope="module")
def clip(lab, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, Any]]:
    """(a 12-frame clip, the model, the clip's golden document)."""
    _, model = lab
    root = tmp_path_factory.mktemp("check-property")
    log = root / "clip.mcap"
    with create_log(log) as writer:
        meta = SequenceMeta("COLD twin", "saarbruecken", "seq1_cloudy2", "cloudy", "A", "test")
        writer.add_sequence(meta, list(drive(2, T0))[:12], odometry(T0, 12))
    golden = root / "clip.golden.json"
    assert run_check(CheckRequest(log, model, golden, update=True)) == 0
    return log, model, json.loads(golden.read_text())


@settings(
    max_examples=examples(30),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_a_damaged_golden_is_refused_or_compared(clip, data: st.DataObject) -> None:
    log, model, doc = clip
    bad = data.draw(mutated(doc))
    with tempfile.TemporaryDirectory() as tmp:
        golden = Path(tmp) / "clip.golden.json"
        golden.write_text(json.dumps(bad))
        try:
            check(log, model, golden)
        except StreamplaceError as exc:
            text = str(exc)
            assert "\n" not in text, text
            assert str(golden) in text or str(log) in text, text
