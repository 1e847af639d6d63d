"""What ``view`` accepts: every message of the results log checked against its topic's
schema (one line naming the log, the topic and the frame), the metadata record checked, and
the logs drawn over the very ones the results were made from (their SHA-256)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest
from resultslab import edit_frame, rewrite
from viewerlab import T0, write_log

from streamplace.cli.view import ViewRequest, run_view


def one_line(capsys: pytest.CaptureFixture[str]) -> str:
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def without(name: str) -> Any:
    return lambda doc: {k: v for k, v in doc.items() if k != name}


def setting(name: str, value: Any) -> Any:
    return lambda doc: {**doc, name: value}


@pytest.mark.parametrize(
    ("topic", "frame", "change", "problem"),
    [
        ("/place/posterior", 7, without("posterior"), "no field 'posterior'"),
        (
            "/place/decision",
            12,
            setting("decision", 9),
            "field 'decision': out of range [-1, 2] (got 9)",
        ),
        (
            "/place/belief",
            3,
            setting("belief", [0.5, 0.5]),
            "field 'belief': not a list of 3 numbers (one per room) (got [0.5, 0.5])",
        ),
        (
            "/place/belief",
            4,
            setting("belief", [0.5, "x", 0.5]),
            "field 'belief': not numbers in [0, 1] (got [0.5, \"x\", 0.5])",
        ),
        ("/place/decision", 5, setting("accepted", "yes"), "field 'accepted': not true or false"),
        ("/place/posterior", 6, setting("log", 1), "field 'log': out of range [0, 0] (got 1)"),
        ("/place/lagged", 8, setting("frame", "8"), "field 'frame': not an integer (got \"8\")"),
        ("/place/smoothed", 9, lambda doc: [doc], "not a JSON object (list)"),
        ("/place/posterior", 10, lambda doc: b"{not json", "the message is not JSON"),
        (
            "/place/posterior",
            11,
            lambda doc: (
                json.dumps({**doc, "posterior": None})
                .replace("null", f"[1{'0' * 400}, 0, 0]")
                .encode()
            ),
            "field 'posterior': not numbers in [0, 1] (got [1000",
        ),
    ],
)
def test_a_malformed_message_is_one_line_naming_log_topic_and_frame(
    replayed, tmp_path: Path, capsys, topic: str, frame: int, change: Any, problem: str
) -> None:
    _, results, _ = replayed
    bad = rewrite(results, tmp_path / "results.mcap", edit_frame(topic, frame, change))
    log = Path(json.loads(_record(results)["logs"])[0])
    assert run_view(ViewRequest((log, bad), rrd=tmp_path / "x.rrd")) == 1
    line = one_line(capsys)
    assert line.startswith(f"streamplace: {bad}: {topic} frame {frame}: {problem}"), line
    assert not (tmp_path / "x.rrd").exists()


def test_a_frame_without_its_decision_is_refused(replayed, tmp_path: Path, capsys) -> None:
    _, results, _ = replayed
    drop = edit_frame("/place/decision", 20, lambda doc: None)
    bad = rewrite(results, tmp_path / "results.mcap", drop)
    log = json.loads(_record(results)["logs"])[0]
    assert run_view(ViewRequest((Path(log), bad), rrd=tmp_path / "x.rrd")) == 1
    assert one_line(capsys) == (
        f"streamplace: {bad}: /place/decision frame 20: no message for the frame"
    )


def test_a_lagged_answer_for_a_frame_never_replayed_is_refused(
    replayed, tmp_path: Path, capsys
) -> None:
    _, results, _ = replayed
    log = Path(json.loads(_record(results)["logs"])[0])
    # the last frame's posterior, decision and belief are gone; its lagged answer is not
    gone = {"/place/posterior", "/place/decision", "/place/belief", "/place/smoothed"}
    last = _frames(results) - 1
    bad = rewrite(
        results,
        tmp_path / "results.mcap",
        lambda t, f, doc: None if (t in gone and f == last) else doc,
    )
    assert run_view(ViewRequest((log, bad), rrd=tmp_path / "x.rrd")) == 1
    assert one_line(capsys) == (
        f"streamplace: {bad}: /place/lagged frame {last}: no such frame replayed"
    )


def test_a_newer_results_format_is_refused_naming_its_version(
    replayed, tmp_path: Path, capsys
) -> None:
    _, results, _ = replayed
    log = Path(json.loads(_record(results)["logs"])[0])

    def newer(records: dict[str, dict[str, str]]) -> dict[str, dict[str, str]]:
        records["streamplace.results"]["format_version"] = "9"
        return records

    bad = rewrite(results, tmp_path / "results.mcap", metadata=newer)
    assert run_view(ViewRequest((log, bad), rrd=tmp_path / "x.rrd")) == 1
    assert one_line(capsys) == (
        f"streamplace: {bad}: results format version 9 is newer than this streamplace reads "
        "(up to 2); upgrade streamplace"
    )


@pytest.mark.parametrize(
    ("field", "value", "problem"),
    [
        ("rooms", '"CR"', "'rooms' is not a list of distinct room names"),
        ("rooms", '["CR", "CR", "KT"]', "'rooms' is not a list of distinct room names"),
        ("settings", "[1]", "'settings' is not a JSON object"),
        ("logs", "{", "'logs' is not JSON"),
        ("log_sha256", '["abc"]', "'log_sha256' holds a value that is not a SHA-256"),
    ],
)
def test_a_damaged_results_record_is_refused(
    replayed, tmp_path: Path, capsys, field: str, value: str, problem: str
) -> None:
    _, results, _ = replayed
    log = Path(json.loads(_record(results)["logs"])[0])

    def damage(records: dict[str, dict[str, str]]) -> dict[str, dict[str, str]]:
        records["streamplace.results"][field] = value
        return records

    bad = rewrite(results, tmp_path / "results.mcap", metadata=damage)
    assert run_view(ViewRequest((log, bad), rrd=tmp_path / "x.rrd")) == 1
    assert one_line(capsys) == (
        f"streamplace: {bad}: damaged streamplace.results metadata ({problem})"
    )


@pytest.mark.slow
def test_another_log_of_the_same_shape_is_refused(replayed, vlab, tmp_path: Path, capsys) -> None:
    """Another drive with as many frames, numbered alike: only its bytes tell it apart."""
    _, results, _ = replayed
    other = write_log(
        tmp_path / "other.mcap",
        [
            ("seq1_cloudy2", 7, T0 + 3_600 * 10**9, 40, None),
            ("seq1_cloudy3", 8, T0 + 7_200 * 10**9, None, 60),
        ],
    )
    assert run_view(ViewRequest((other, results), rrd=tmp_path / "x.rrd")) == 1
    line = one_line(capsys)
    assert line.startswith(
        f"streamplace: {results}: {other} is not the log it was replayed from ({vlab[0]}): "
        "its SHA-256 is "
    ), line
    assert not (tmp_path / "x.rrd").exists()
    # the same bytes under another name are the same log
    copy = tmp_path / "copy.mcap"
    shutil.copy(vlab[0], copy)
    assert run_view(ViewRequest((copy, results), rrd=tmp_path / "x.rrd")) == 0


def test_a_bad_output_is_said_before_the_logs_are_read(
    replayed, vlab, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An existing --rrd (no --force) is refused before any log is hashed or read."""
    import importlib

    view_module = importlib.import_module("streamplace.viewer.view")  # the module, not view()

    def unread(*args: object) -> None:
        raise AssertionError("the logs were read before the output was checked")

    monkeypatch.setattr(view_module, "check_logs_match", unread)
    monkeypatch.setattr(view_module, "open_input", unread)
    _, results, _ = replayed
    rrd = tmp_path / "x.rrd"
    rrd.write_bytes(b"the user's timeline")
    assert run_view(ViewRequest((vlab[0], results), rrd=rrd)) == 2
    assert "output exists" in one_line(capsys)
    assert rrd.read_bytes() == b"the user's timeline"


def _record(results: Path) -> dict[str, str]:
    from streamplace.logs import read_metadata

    return dict(read_metadata(results))["streamplace.results"]


def _frames(results: Path) -> int:
    from mcap.reader import make_reader

    with results.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    by_topic = {c.topic: c.id for c in summary.channels.values()}
    return summary.statistics.channel_message_counts[by_topic["/place/belief"]]


def test_a_version_1_results_log_without_digests_is_still_drawn(
    replayed, tmp_path: Path, capsys
) -> None:
    _, results, _ = replayed
    log = Path(json.loads(_record(results)["logs"])[0])

    def version_1(records: dict[str, dict[str, str]]) -> dict[str, dict[str, str]]:
        record = records["streamplace.results"]
        record.pop("log_sha256")
        record["format_version"] = "1"
        return records

    old = rewrite(results, tmp_path / "results.mcap", metadata=version_1)
    assert run_view(ViewRequest((log, old), rrd=tmp_path / "x.rrd")) == 0
    assert (tmp_path / "x.rrd").exists()


def test_results_that_name_a_results_log_as_their_input_say_so(
    replayed, tmp_path: Path, capsys
) -> None:
    _, results, _ = replayed
    other = shutil.copy(results, tmp_path / "other-results.mcap")

    def names_results(records: dict[str, dict[str, str]]) -> dict[str, dict[str, str]]:
        record = records["streamplace.results"]
        record.pop("log_sha256")
        record["format_version"] = "1"
        record["logs"] = json.dumps([str(other)])
        return records

    bad = rewrite(results, tmp_path / "results.mcap", metadata=names_results)
    assert run_view(ViewRequest((bad,), rrd=tmp_path / "x.rrd")) == 1
    assert one_line(capsys) == (
        f"streamplace: {other}: a results log (replay -o), not a recording; "
        "replay and check read the logs that pack writes, view reads results logs"
    )
