"""The ``render`` command (streamplace.twin.job), end to end with the real renderer on
short clips, and through ``pack`` and ``info``."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from builders import synthetic_rows, write_sequence
from click.testing import CliRunner

from streamplace.cli.twin import render_command, run_render
from streamplace.cold import CONDITIONS, Pose, open_sequence
from streamplace.errors import UsageError
from streamplace.twin import RenderRequest
from streamplace.twin.job import job_from_procedural


def fake_renderer(plan, keep_free, condition, run_seed):
    assert keep_free.shape == plan.shape and keep_free.any()

    def render(pose: Pose, yaw_rate: float) -> bytes:
        ok, buf = cv2.imencode(".jpeg", np.full((8, 8, 3), 128, np.uint8))
        assert ok
        return bytes(buf.tobytes())

    return render


def files(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def one_line_error(err: str, *fragments: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("streamplace: ")
    for fragment in fragments:
        assert fragment in lines[0]


CLIP = {"start": 120, "every": 211, "max_frames": 3, "progress": False}


@pytest.fixture(scope="module")
def cloudy(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cloudy")
    assert run_render(RenderRequest(out, procedural=3, condition="cloudy", **CLIP)) == 0
    return out / "twin3" / "seq1_cloudy1"


def test_procedural_clip_is_a_cold_sequence(cloudy: Path) -> None:
    seq = open_sequence(cloudy)
    assert (seq.info.lab, seq.info.name, seq.info.path_kind) == (
        "twin3",
        "seq1_cloudy1",
        "standard",
    )
    frames = list(seq.frames())
    assert len(frames) == 3
    full = job_from_procedural(3, 1, "cloudy", None).frames
    assert [f.image_name for f in frames] == [f.name for f in full[120::211][:3]]
    for frame in frames:
        image = cv2.imdecode(np.frombuffer(frame.read_jpeg(), np.uint8), cv2.IMREAD_COLOR)
        assert image.shape == (480, 640, 3)
        assert image.std() > 5  # a picture, not a flat fill
    assert len(list(seq.odometry())) == 3
    doc = json.loads((cloudy / "twin.json").read_text())
    assert doc["source"] == "procedural:3" and doc["path"] == "standard"
    assert doc["clip"]["every"] == 211


def test_same_seed_same_bytes_and_conditions_change_only_appearance(cloudy, tmp_path) -> None:
    assert run_render(RenderRequest(tmp_path / "a", procedural=3, condition="cloudy", **CLIP)) == 0
    assert files(tmp_path / "a" / "twin3" / "seq1_cloudy1") == files(cloudy)
    assert run_render(RenderRequest(tmp_path / "b", procedural=3, condition="night", **CLIP)) == 0
    night = tmp_path / "b" / "twin3" / "seq1_night1"
    a, b = files(cloudy), files(night)
    assert a["localization/places.lst"] == b["localization/places.lst"]
    assert a["odom_scans/odom.tdf"] == b["odom_scans/odom.tdf"]
    images = [k for k in a if k.startswith("std_cam/")]
    assert images == [k for k in b if k.startswith("std_cam/")]
    for key in images:
        day = cv2.imdecode(np.frombuffer(a[key], np.uint8), cv2.IMREAD_GRAYSCALE)
        dark = cv2.imdecode(np.frombuffer(b[key], np.uint8), cv2.IMREAD_GRAYSCALE)
        assert dark.mean() < day.mean()


def test_a_clip_frame_equals_the_same_frame_of_another_clip(cloudy, tmp_path) -> None:
    # the scene is built for the whole path, so what a frame shows does not depend on the clip
    assert (
        run_render(
            RenderRequest(tmp_path, procedural=3, condition="cloudy", start=331, max_frames=1)
        )
        == 0
    )
    one = files(tmp_path / "twin3" / "seq1_cloudy1")
    key = next(k for k in one if k.startswith("std_cam/"))
    assert one[key] == files(cloudy)[key]


def test_real_label_file_is_reproduced_exactly(cold_samples: Path, tmp_path: Path, capsys) -> None:
    source = cold_samples / "saarbruecken" / "seq3_cloudy1" / "localization" / "places.lst"
    code = run_render(
        RenderRequest(tmp_path, places=source, condition="night"), renderer=fake_renderer
    )
    assert code == 0
    assert "rendered 858 frames" in capsys.readouterr().out
    folder = tmp_path / "saarbruecken" / "seq3_night1"
    assert (folder / "localization" / "places.lst").read_bytes() == source.read_bytes()
    seq = open_sequence(folder)
    assert seq.info.part == "B" and seq.info.condition == "night"
    assert len(list(seq.odometry())) == 858
    assert len(list((folder / "std_cam").iterdir())) == 858


def test_real_label_file_clip_with_the_renderer(cold_samples: Path, tmp_path: Path) -> None:
    source = cold_samples / "freiburg" / "seq1_cloudy1" / "localization" / "places.lst"
    assert (
        run_render(
            RenderRequest(tmp_path, places=source, condition="sunny", every=500, progress=False)
        )
        == 0
    )
    seq = open_sequence(tmp_path / "freiburg" / "seq1_sunny1")
    frames = list(seq.frames())
    original = [line.split() for line in source.read_text().splitlines()][::500]
    assert [(f.image_name, f.label.text) for f in frames] == [tuple(r) for r in original]
    for frame in frames:
        image = cv2.imdecode(np.frombuffer(frame.read_jpeg(), np.uint8), cv2.IMREAD_COLOR)
        assert image.shape == (480, 640, 3)


@pytest.mark.parametrize(
    ("options", "fields"),
    [
        ({}, ("places", "procedural")),  # no source
        ({"places": Path("x.lst"), "procedural": 1}, ("places", "procedural")),  # two
        ({"procedural": 1, "condition": "foggy"}, ("condition",)),
        ({"places": Path("x.lst"), "sequence": 2}, ("sequence", "procedural", "places")),
        ({"procedural": 1, "jobs": 0}, ("jobs",)),
        ({"procedural": 1, "jobs": 2, "scheduler": "tcp://127.0.0.1:1"}, ("scheduler", "jobs")),
    ],
)
def test_a_request_against_its_rules_is_refused_when_made(
    tmp_path: Path, options: dict[str, object], fields: tuple[str, ...]
) -> None:
    with pytest.raises(UsageError) as refused:
        RenderRequest(tmp_path, **{"condition": "cloudy", **options})  # type: ignore[arg-type]
    assert refused.value.fields == fields
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("args", "said"),
    [
        ([], "streamplace: give exactly one of --places PLACES.lst and --procedural SEED"),
        (
            ["--procedural", "1", "--places", "x.lst"],
            "streamplace: give exactly one of --places PLACES.lst and --procedural SEED",
        ),
        (
            ["--places", "x.lst", "--sequence", "2"],
            "streamplace: --sequence is for --procedural; --places takes N from the path",
        ),
    ],
)
def test_the_command_line_says_a_broken_rule_in_one_line(
    tmp_path: Path, args: list[str], said: str
) -> None:
    result = CliRunner().invoke(
        render_command, [*args, "--condition", "cloudy", "-o", str(tmp_path)]
    )
    assert result.exit_code == 2
    assert result.output.strip() == said
    assert list(tmp_path.iterdir()) == []


def test_user_errors_are_one_line(tmp_path: Path, capsys) -> None:
    missing = tmp_path / "lab" / "seq1_cloudy1" / "localization" / "places.lst"
    assert run_render(RenderRequest(tmp_path, places=missing, condition="cloudy")) == 1
    one_line_error(capsys.readouterr().err, str(missing), "no such label file")
    assert (
        run_render(RenderRequest(tmp_path, places=tmp_path / "places.txt", condition="cloudy")) == 2
    )
    one_line_error(capsys.readouterr().err, "localization/places.lst")
    assert run_render(RenderRequest(tmp_path, procedural=-3, condition="cloudy")) == 2
    one_line_error(capsys.readouterr().err, "non-negative")
    assert run_render(RenderRequest(tmp_path, procedural=1, sequence=0, condition="cloudy")) == 2
    one_line_error(capsys.readouterr().err, "--sequence")
    assert run_render(RenderRequest(tmp_path, procedural=1, condition="cloudy", every=0)) == 2
    one_line_error(capsys.readouterr().err, "--every")


def test_outputs_are_protected(tmp_path: Path, capsys) -> None:
    seq = write_sequence(
        tmp_path / "data" / "lab" / "seq1_cloudy1", synthetic_rows(12), images=False
    )
    places = seq / "localization" / "places.lst"
    before = places.read_bytes()
    # rendering into the source's own folder would overwrite the real labels
    assert (
        run_render(
            RenderRequest(tmp_path / "data", places=places, condition="cloudy"),
            renderer=fake_renderer,
        )
        == 2
    )
    one_line_error(capsys.readouterr().err, "source sequence")
    assert places.read_bytes() == before
    assert (
        run_render(
            RenderRequest(tmp_path / "out", places=places, condition="cloudy"),
            renderer=fake_renderer,
        )
        == 0
    )
    capsys.readouterr()
    assert (
        run_render(
            RenderRequest(tmp_path / "out", places=places, condition="cloudy"),
            renderer=fake_renderer,
        )
        == 2
    )
    one_line_error(capsys.readouterr().err, "exists", "--force")
    request = RenderRequest(tmp_path / "out", "cloudy", places=places, force=True, max_frames=5)
    assert run_render(request, renderer=fake_renderer) == 0
    assert len(list(open_sequence(tmp_path / "out" / "lab" / "seq1_cloudy1").frames())) == 5


def test_click_command(tmp_path: Path) -> None:
    runner = CliRunner()
    args = ["--procedural", "2", "--sequence", "2", "--condition", "sunny", "-o", str(tmp_path)]
    result = runner.invoke(render_command, [*args, "--max-frames", "2", "--every", "300"])
    assert result.exit_code == 0, result.output
    assert "rendered 2 frames" in result.output
    seq = open_sequence(tmp_path / "twin2" / "seq2_sunny1")
    assert seq.info.path_kind == "extended"
    again = runner.invoke(render_command, [*args, "--max-frames", "1"])
    assert again.exit_code == 2
    assert "exists" in again.output


def test_pack_and_info_read_a_rendered_sequence(cloudy: Path, tmp_path: Path, capsys) -> None:
    from streamplace.cli import InfoRequest, PackRequest, run_info, run_pack
    from streamplace.logs import iter_frames

    log = tmp_path / "twin.mcap"
    assert run_pack(PackRequest((cloudy,), log, progress=False)) == 0
    assert run_info(InfoRequest(log)) == 0
    out = capsys.readouterr().out
    assert "frames:    3" in out
    back = list(iter_frames(log))
    seq = list(open_sequence(cloudy).frames())
    assert [f.jpeg for f in back] == [f.read_jpeg() for f in seq]
    assert [f.label.text if f.label else None for f in back] == [f.label.text for f in seq]
    assert [f.image_name for f in back] == [f.image_name for f in seq]
    assert all(f.odom is not None for f in back)


def test_runs_are_separate_drives() -> None:
    """COLD's <cond>K: run 2 is another drive (and later in time); conditions share a drive."""
    from streamplace.twin.job import job_from_procedural

    first = job_from_procedural(3, 1, "cloudy", None)
    night = job_from_procedural(3, 1, "night", None)
    second = job_from_procedural(3, 1, "cloudy", None, run=2)
    assert (first.name, second.name) == ("seq1_cloudy1", "seq1_cloudy2")
    assert [f.pose for f in night.frames] == [f.pose for f in first.frames]
    assert [f.pose for f in second.frames] != [f.pose for f in first.frames]
    assert second.frames[0].stamp_ns > first.frames[-1].stamp_ns  # they pack into one log
    assert second.meta["visits"] == first.meta["visits"]  # the same kind of path


def test_conditions_of_one_drive_share_its_run_to_run_changes() -> None:
    from streamplace.twin.job import job_from_procedural

    seeds = {c: job_from_procedural(3, 1, c, None, run=2).run_seed for c in CONDITIONS}
    assert len(set(seeds.values())) == 1
    assert job_from_procedural(3, 1, "cloudy", None, run=1).run_seed != seeds["cloudy"]
