"""What ``check`` accepts as a golden: one that fits its schema (no NaN, a room list that is
the model's, every field with its type), made for this clip (its bytes under any name, or
its name and frame times), whose truth is the clip's labels; a truncated clip and a golden
for another clip are said as such, not listed as regressions."""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from replaylab import ROUTE, T0, drive, odometry

from streamplace.cli import CheckRequest, run_check
from streamplace.cold import PlaceLabel
from streamplace.logs import SequenceMeta, create_log

#: the tests replay clips through a trained model
pytestmark = pytest.mark.slow


def write_clip(
    path: Path,
    seed: int,
    start: int,
    n: int = 30,
    *,
    source: str = "test",
    relabel: dict[int, str] | None = None,
) -> Path:
    """A clip of the first ``n`` frames of a drive; ``source``, the folder its metadata says
    it was packed from; ``relabel``, other labels of some frames (frame: label)."""
    frames = list(drive(seed, start))[:n]
    for i, label in (relabel or {}).items():
        frames[i] = frames[i]._replace(label=PlaceLabel.parse(label))
    path.parent.mkdir(parents=True, exist_ok=True)
    with create_log(path) as writer:
        meta = SequenceMeta("COLD twin", "saarbruecken", "seq1_cloudy2", "cloudy", "A", source)
        writer.add_sequence(meta, frames, odometry(start, n))
    return path


@pytest.fixture(scope="module")
def clip(lab, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """(a 30-frame clip, the model, the clip's golden)."""
    _, model = lab
    root = tmp_path_factory.mktemp("check-golden")
    log = write_clip(root / "clip.mcap", 2, T0)
    golden = root / "clip.golden.json"
    assert run_check(CheckRequest(log, model, golden, update=True)) == 0
    return log, model, golden


def edited(golden: Path, tmp_path: Path, change: Callable[[dict[str, Any]], None]) -> Path:
    doc = json.loads(golden.read_text())
    change(doc)
    out = tmp_path / "edited.golden.json"
    out.write_text(json.dumps(doc))
    return out


def one_line(err: str) -> str:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def set_(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def change(doc: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        target: Any = doc
        for key in parents:
            target = target[int(key)] if isinstance(target, list) else target[key]
        if isinstance(target, list):
            target[int(last)] = value
        else:
            target[last] = value

    return change


def drop(name: str) -> Callable[[dict[str, Any]], None]:
    return lambda doc: doc.pop(name) and None


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        (
            set_("frames.4.posterior.1", math.nan),
            "frame 4: 'posterior' is not one number in [0, 1] per room (3)",
        ),
        (set_("figures.accuracy.filtered", math.nan), "'figures.accuracy.filtered' is nan"),
        (set_("rooms", ["CR", "CR", "KT"]), "'rooms' is not a list of distinct room names"),
        (set_("frames.2.filtered", "LAB"), "frame 2: 'filtered' is 'LAB', not one of the rooms"),
        (drop("frames"), "'frames' is missing or not a list"),
        (drop("rooms"), "'rooms' is missing or not a list"),
        (set_("settings.threshold", "0.5"), "setting 'threshold' is '0.5', not a number"),
        (
            set_("settings.localization", "on"),
            "setting 'localization' is 'on', not null or an object",
        ),
        (
            set_("settings.localization", {"particles": 3000, "walls": 2}),
            "setting 'localization' has unknown fields ['walls']",
        ),
        (
            set_("settings.localization", {"particles": "many"}),
            "setting 'localization' field 'particles' is 'many', not a number",
        ),
        (
            set_("settings.localization", {"particles": 1}),
            "its replay settings are out of range (localization: particles must be at least 2)",
        ),
        (set_("frames.3.time_ns", "soon"), "frame 3: 'time_ns' is 'soon', not an integer"),
        (set_("frames.5.frame", 9), "frame 5 is numbered 9"),
        (
            set_("clip_sha256", "C0FFEE"),
            "'clip_sha256' is 'C0FFEE', not a SHA-256 (64 hex digits)",
        ),
    ],
)
def test_a_golden_off_its_schema_is_refused_before_any_replay(
    clip, tmp_path: Path, capsys, change: Callable[[dict[str, Any]], None], problem: str
) -> None:
    log, model, golden = clip
    bad = edited(golden, tmp_path, change)
    assert run_check(CheckRequest(log, model, bad)) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"streamplace: {bad}: not a valid golden file: {problem}"), line


def test_a_golden_whose_rooms_are_not_the_models_is_refused(clip, tmp_path: Path, capsys) -> None:
    """A valid room list, in another order: every decision would read as another room."""
    log, model, golden = clip
    rooms = json.loads(golden.read_text())["rooms"]
    bad = edited(golden, tmp_path, set_("rooms", rooms[::-1]))
    assert run_check(CheckRequest(log, model, bad)) == 2
    assert one_line(capsys.readouterr().err) == (
        f"streamplace: {bad}: the golden's rooms {rooms[::-1]} are not the model's rooms "
        f"{rooms} (a golden for another model)"
    )


def test_a_golden_for_another_clip_is_said_as_such(clip, tmp_path: Path, capsys) -> None:
    _, model, golden = clip
    other = write_clip(tmp_path / "other.mcap", 3, T0 + 3_600 * 10**9)
    assert run_check(CheckRequest(other, model, golden)) == 2
    assert one_line(capsys.readouterr().err) == (
        f"streamplace: {golden}: golden for another clip (clip.mcap), not other.mcap: "
        "its frames are at other times; give the clip's own golden"
    )
    # --update does not replace another clip's golden either
    before = golden.read_bytes()
    assert run_check(CheckRequest(other, model, golden, update=True)) == 2
    assert "golden for another clip" in capsys.readouterr().err
    assert golden.read_bytes() == before


def test_the_same_clip_under_another_name_is_compared(clip, tmp_path: Path, capsys) -> None:
    log, model, golden = clip
    renamed = tmp_path / "renamed.mcap"
    shutil.copy(log, renamed)
    assert run_check(CheckRequest(renamed, model, golden)) == 0
    assert "matches" in capsys.readouterr().out


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_golden_records_its_clip_s_bytes(clip) -> None:
    log, _, golden = clip
    doc = json.loads(golden.read_text())
    assert doc["clip"] == "clip.mcap" and doc["clip_sha256"] == sha256(log)


def test_another_clip_at_the_same_frame_times_is_refused(clip, tmp_path: Path, capsys) -> None:
    """The same frames packed from elsewhere, under another name: they replay as the golden
    says, but they are not the clip the golden was made for."""
    log, model, golden = clip
    assert run_check(CheckRequest(log, model, golden)) == 0  # the golden's own clip matches
    assert "matches" in capsys.readouterr().out
    other = write_clip(tmp_path / "other.mcap", 2, T0, source="elsewhere")
    assert run_check(CheckRequest(other, model, golden)) == 2
    assert one_line(capsys.readouterr().err) == (
        f"streamplace: {golden}: golden for another clip (clip.mcap, SHA-256 "
        f"{sha256(log)[:12]}), not other.mcap (SHA-256 {sha256(other)[:12]}): other bytes "
        "at the same frame times; give the clip's own golden"
    )
    before = golden.read_bytes()
    assert run_check(CheckRequest(other, model, golden, update=True)) == 2
    assert "golden for another clip (clip.mcap, SHA-256" in capsys.readouterr().err
    assert golden.read_bytes() == before


def test_the_clip_copied_elsewhere_with_its_golden_renamed_matches(
    clip, tmp_path: Path, capsys
) -> None:
    log, model, golden = clip
    copy = tmp_path / "elsewhere" / "copy.mcap"
    copy.parent.mkdir()
    shutil.copy(log, copy)
    renamed = shutil.copy(golden, tmp_path / "renamed.json")
    assert run_check(CheckRequest(copy, model, renamed)) == 0
    assert "matches" in capsys.readouterr().out


def test_the_bytes_decide_over_the_name_the_golden_gives(clip, tmp_path: Path, capsys) -> None:
    """A golden's clip name is where its clip was: the clip its digest names is its own."""
    log, model, golden = clip
    moved = edited(golden, tmp_path, set_("clip", "moved.mcap"))
    assert run_check(CheckRequest(log, model, moved)) == 0
    assert "matches" in capsys.readouterr().out


def test_a_clip_under_the_golden_s_name_at_other_times_is_refused(
    clip, tmp_path: Path, capsys
) -> None:
    log, model, golden = clip
    other = write_clip(tmp_path / "another" / log.name, 3, T0 + 3_600 * 10**9)
    assert run_check(CheckRequest(other, model, golden)) == 2
    assert one_line(capsys.readouterr().err) == (
        f"streamplace: {golden}: golden for another clip (clip.mcap), not {other}: "
        "its frames are at other times; give the clip's own golden"
    )


def test_the_clip_repacked_under_its_name_is_compared(clip, tmp_path: Path, capsys) -> None:
    """Other bytes (metadata) under the golden's clip name at its frame times: the clip
    changed, compared frame by frame (here nothing the golden pins changed)."""
    log, model, golden = clip
    repacked = write_clip(tmp_path / "repacked" / log.name, 2, T0, source="elsewhere")
    assert sha256(repacked) != sha256(log)
    assert run_check(CheckRequest(repacked, model, golden)) == 0
    assert "matches" in capsys.readouterr().out


def test_a_golden_without_the_clip_s_digest_is_checked_by_name_and_times(
    clip, tmp_path: Path, capsys
) -> None:
    """Goldens made before ``clip_sha256`` was recorded: the clip's own, also renamed at
    its frame times, is compared; another clip at other times is refused."""
    log, model, golden = clip
    old = edited(golden, tmp_path, drop("clip_sha256"))
    assert run_check(CheckRequest(log, model, old)) == 0
    renamed = shutil.copy(log, tmp_path / "renamed.mcap")
    assert run_check(CheckRequest(renamed, model, old)) == 0
    assert capsys.readouterr().out.count("matches") == 2
    other = write_clip(tmp_path / "another" / log.name, 3, T0 + 3_600 * 10**9)
    assert run_check(CheckRequest(other, model, old)) == 2
    assert "its frames are at other times" in one_line(capsys.readouterr().err)


def test_a_golden_whose_truth_is_not_the_clip_s_labels_is_refused(
    clip, tmp_path: Path, capsys
) -> None:
    log, model, golden = clip
    assert run_check(CheckRequest(log, model, golden)) == 0  # its own truth matches
    assert "matches" in capsys.readouterr().out
    frames = json.loads(golden.read_text())["frames"]
    assert frames[4]["truth"] == frames[7]["truth"] == "CR"

    def change(doc: dict[str, Any]) -> None:
        doc["frames"][4]["truth"] = ""
        doc["frames"][7]["truth"] = "KT"

    bad = edited(golden, tmp_path, change)
    assert run_check(CheckRequest(log, model, bad)) == 2
    assert one_line(capsys.readouterr().err) == (
        f"streamplace: {bad}: the golden's truth is not the labels of clip.mcap: frame 4 "
        f"(t={frames[4]['time_ns']}) is unlabelled in the golden, CR in the clip; 2 of 30 "
        "frames differ (a relabelled clip: remake its golden with --update)"
    )


def test_a_relabelled_clip_is_refused_and_its_golden_remade_with_update(
    clip, tmp_path: Path, capsys
) -> None:
    log, model, golden = clip
    relabelled = write_clip(
        tmp_path / "relabelled" / log.name, 2, T0, relabel=dict.fromkeys(range(10, 15), "KT-A")
    )
    mine = shutil.copy(golden, tmp_path / "mine.golden.json")
    assert run_check(CheckRequest(relabelled, model, mine)) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"streamplace: {mine}: the golden's truth is not the labels of "), line
    assert "frame 10 (t=" in line and "is CR in the golden, KT in the clip; 5 of 30" in line
    assert run_check(CheckRequest(relabelled, model, mine, update=True)) == 0
    out = capsys.readouterr().out
    assert out.count(": truth CR -> KT") == 5, out
    assert (
        run_check(CheckRequest(relabelled, model, mine)) == 0
    )  # the remade golden holds its labels
    assert "matches" in capsys.readouterr().out


@pytest.mark.slow  # replays the lab's two drives (more than one chunk) twice
def test_a_truncated_clip_is_said_as_such(lab, tmp_path: Path, capsys) -> None:
    log, model = lab
    golden = tmp_path / "lab.golden.json"
    assert run_check(CheckRequest(log, model, golden, update=True)) == 0
    capsys.readouterr()
    data = log.read_bytes()
    (tmp_path / "cut").mkdir()
    cut = tmp_path / "cut" / log.name
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert run_check(CheckRequest(cut, model, golden)) == 1
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"streamplace: {cut}: truncated clip ("), line
    assert line.endswith(f"complete frames of the golden's {2 * len(ROUTE)}; not compared"), line


def test_update_from_a_truncated_clip_never_rewrites_the_golden(
    lab, tmp_path: Path, capsys
) -> None:
    log, model = lab
    golden = tmp_path / "lab.golden.json"
    assert run_check(CheckRequest(log, model, golden, update=True)) == 0
    before = golden.read_bytes()
    capsys.readouterr()
    data = log.read_bytes()
    (tmp_path / "cut").mkdir()
    cut = tmp_path / "cut" / log.name
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert run_check(CheckRequest(cut, model, golden, update=True)) == 1
    assert one_line(capsys.readouterr().err).startswith(f"streamplace: {cut}: truncated clip (")
    assert golden.read_bytes() == before


def test_a_results_log_given_as_the_clip_is_called_a_results_log(
    clip, tmp_path: Path, capsys
) -> None:
    from streamplace.replay import run_replay

    log, model, golden = clip
    results = tmp_path / "clip.mcap"  # even under the clip's own name
    run_replay([log], model, out=results)
    assert run_check(CheckRequest(results, model, golden)) == 1
    assert one_line(capsys.readouterr().err) == (
        f"streamplace: {results}: a results log (replay -o), not a recording; "
        "replay and check read the logs that pack writes, view reads results logs"
    )


@pytest.mark.parametrize(
    ("key", "value", "problem"),
    [
        ("batch", "64", "setting 'batch' is '64', not an integer"),
        ("observation", "hmm", "setting 'observation' is not one a golden stores"),
        ("stay", 7.0, "its replay settings are out of range (stay must be in (0, 1], got 7.0)"),
    ],
)
def test_a_hand_added_setting_is_checked_too(
    clip, tmp_path: Path, capsys, key: str, value: object, problem: str
) -> None:
    log, model, golden = clip
    bad = edited(golden, tmp_path, set_(f"settings.{key}", value))
    assert run_check(CheckRequest(log, model, bad)) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"streamplace: {bad}: not a valid golden file: {problem}"), line


def test_a_golden_s_text_never_becomes_the_observation_model() -> None:
    """The observation model is an object; a golden's settings hold only its name (as
    observation_model), so a stored 'observation' string is never passed to the replay."""
    from streamplace.evaluate.check import config_from

    config = config_from({"settings": {"observation": "hmm", "lag": 2.0}}, {})
    assert config.observation is None and config.lag == 2.0
