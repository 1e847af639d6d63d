"""``view`` on hypothesis-made results logs: any message or metadata field removed, retyped
or out of range. Nothing but streamplace's own error escapes, and a refusal is one line
that names the results log."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from jsonmutate import VALUES, mutated
from profiles import examples
from resultslab import rewrite

from streamplace.errors import StreamplaceError
from streamplace.replay import Clip, ReplayConfig, run_replay
from streamplace.replay.results import TOPICS
from streamplace.viewer import RerunOutputs, view

FRAMES = 12

pytestmark = pytest.mark.slow  # ~30 views of a 12-frame replay, some drawn in full


@pytest.fixture(scope="module")
def small(vlab, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, Any]]:
    """(the lab's log, the results of its first frames replayed with --smooth, the
    messages of those results by (topic, frame))."""
    from mcap.reader import make_reader

    log, model = vlab
    out = tmp_path_factory.mktemp("view-property") / "results.mcap"
    run_replay([log], model, ReplayConfig(smooth=True), Clip(max_frames=FRAMES), out=out)
    with out.open("rb") as f:
        docs = {
            (c.topic, m.sequence): json.loads(m.data) for _, c, m in make_reader(f).iter_messages()
        }
    return log, out, docs


def _view(log: Path, results: Path, root: Path) -> None:
    try:
        view([log, results], RerunOutputs(rrd=root / "x.rrd", force=True))
    except StreamplaceError as exc:
        text = str(exc)
        assert "\n" not in text, text
        assert str(results) in text or str(log) in text, text


@settings(
    max_examples=examples(30),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_a_damaged_message_is_refused_or_drawn(small, data: st.DataObject) -> None:
    log, results, docs = small
    topic = data.draw(st.sampled_from(sorted(TOPICS)))
    frames = sorted(f for t, f in docs if t == topic)
    frame = data.draw(st.sampled_from(frames))
    bad_doc = data.draw(mutated(docs[(topic, frame)]))

    def edit(t: str, f: int, doc: Any) -> Any:
        return bad_doc if (t, f) == (topic, frame) else doc

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        _view(log, rewrite(results, root / "results.mcap", edit), root)


@settings(
    max_examples=examples(30),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_a_damaged_metadata_record_is_refused_or_drawn(small, data: st.DataObject) -> None:
    log, results, _ = small
    from streamplace.logs import read_metadata

    records = {name: dict(r) for name, r in read_metadata(results)}
    name = data.draw(st.sampled_from(sorted(records)))
    field = data.draw(st.sampled_from(sorted(records[name])))
    text = records[name][field]
    try:
        value = json.loads(text)
    except ValueError:
        value = text
    if data.draw(st.booleans()):
        records[name].pop(field)
    else:
        new = data.draw(st.one_of(mutated(value), VALUES))
        records[name][field] = new if isinstance(new, str) else json.dumps(new)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        _view(log, rewrite(results, root / "results.mcap", metadata=lambda _: records), root)
