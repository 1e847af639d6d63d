"""One building per lab part from several label files (streamplace.twin.plans.building), rooms as
rectilinear boxes, and other runs along a real path (streamplace.twin.routes.redrive)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from builders import write_sequence

from streamplace.cli.twin import run_render
from streamplace.cold import Pose, format_image_name
from streamplace.errors import UsageError
from streamplace.twin import RenderRequest
from streamplace.twin.job import jobs_from_places, render_sequences
from streamplace.twin.plans.building import Building, build, read_label_file
from streamplace.twin.probe import nearest_neighbour, tiny_images
from streamplace.twin.render.renderer import Renderer
from streamplace.twin.scene.build import build_scene

T0 = 1_150_000_000_000_000_000


def places(root: Path, name: str) -> Path:
    return root / name / "localization" / "places.lst"


def corridor_rows(
    shift: tuple[float, float] = (0.0, 0.0), wobble: float = 0.0, turn_deg: float = 0.0
) -> list[tuple[str, str]]:
    """A 12 m corridor along x (weaving ``wobble`` m either side), then up into an office;
    all ``shift``ed and turned by ``turn_deg`` about the origin."""
    pts = [(0.1 * k, wobble * math.sin(0.1 * k * 1.3), "CR-A") for k in range(121)]
    pts += [(12.0, 0.1 * (k + 1), "CR-A" if k < 14 else "1PO-A") for k in range(35)]
    c, s = math.cos(math.radians(turn_deg)), math.sin(math.radians(turn_deg))
    rows = []
    for k, (x, y, label) in enumerate(pts):
        pose = Pose(c * x - s * y + shift[0], s * x + c * y + shift[1], math.radians(turn_deg))
        rows.append((format_image_name(T0 + k * 204_000_000, pose), label))
    return rows


def synthetic_lab(root: Path, **variants: dict[str, object]) -> list[Path]:
    """Label files (no images) of one lab: ``seq<N>_cloudy1`` -> corridor_rows(**kwargs)."""
    out = []
    for name, kwargs in variants.items():
        write_sequence(root / "lab" / name, corridor_rows(**kwargs), images=False)  # type: ignore[arg-type]
        out.append(places(root / "lab", name))
    return out


def in_own_room(building: Building, frames: list, label_of_cell: dict) -> np.ndarray:
    """Per frame: in its labelled room, or sharing its cell with a frame of another room
    (a doorway crossed inside one 0.1 m cell, where one cell cannot hold both rooms)."""
    out = []
    for f in frames:
        p = building.to_plan(f.pose)
        shared = len(label_of_cell[building.plan.cell_of(p.x, p.y)]) > 1
        out.append(building.label_at(f.pose) == f.label.text or shared)
    return np.array(out)


def cell_labels(building: Building) -> dict:
    cells: dict = {}
    for source in building.sources:
        for f in source.frames:
            p = building.to_plan(f.pose)
            cells.setdefault(building.plan.cell_of(p.x, p.y), set()).add(f.label.text)
    return cells


@pytest.fixture(scope="module")
def saarbruecken_b(cold_samples: Path) -> Building:
    lab = cold_samples / "saarbruecken"
    return build([read_label_file(places(lab, s)) for s in ("seq4_cloudy1", "seq3_cloudy1")])


def test_two_label_files_of_one_part_make_one_floor(saarbruecken_b: Building) -> None:
    b = saarbruecken_b
    assert [s.info.name for s in b.sources] == ["seq3_cloudy1", "seq4_cloudy1"]
    assert b.part == "B" and b.offset < 0.2
    # the rooms of both files, each once
    assert sorted(b.plan.labels) == ["1PO-B", "CR-B", "KT-B", "PA-B", "TL-B"]
    cells = cell_labels(b)
    shared = 0
    for source in b.sources:
        frames = list(source.frames)
        assert all(b.on_free_floor(f.pose) for f in frames), source.info.name
        assert in_own_room(b, frames, cells).all(), source.info.name
        shared += sum(b.label_at(f.pose) != f.label.text for f in frames)
    # only door cells that hold frames of two rooms: 2 of the 2229 frames
    assert shared <= 4


def test_the_building_does_not_depend_on_the_order_of_the_files(
    cold_samples: Path, saarbruecken_b: Building
) -> None:
    lab = cold_samples / "saarbruecken"
    again = build([read_label_file(places(lab, s)) for s in ("seq3_cloudy1", "seq4_cloudy1")])
    assert again.plan.labels == saarbruecken_b.plan.labels
    assert np.array_equal(again.plan.rooms, saarbruecken_b.plan.rooms)
    assert np.array_equal(again.plan.walls, saarbruecken_b.plan.walls)


def test_one_room_looks_the_same_in_both_sequences(cold_samples: Path) -> None:
    lab = cold_samples / "saarbruecken"
    jobs = jobs_from_places([places(lab, "seq3_cloudy1"), places(lab, "seq4_cloudy1")], "cloudy", 7)
    seq3, seq4 = jobs
    assert seq3.plan is seq4.plan and np.array_equal(seq3.keep_free, seq4.keep_free)
    scene3 = build_scene(seq3.plan, keep_free=seq3.keep_free)
    scene4 = build_scene(seq4.plan, keep_free=seq4.keep_free)
    assert scene3.boxes == scene4.boxes
    # a pose of seq4 in the toilet, seen in the scene of either sequence: the same image
    frame = next(f for f in seq4.frames[200:] if f.label == "TL-B")
    pose = Pose(*frame.pose)
    from streamplace.twin.plans.building import turn

    view = turn(pose, -seq4.rotation)
    a = Renderer(scene3, "cloudy", 7).render(view)
    b = Renderer(scene4, "cloudy", 7).render(view)
    assert np.array_equal(a, b)
    # with each sequence's own run-to-run changes the room still looks alike
    c = Renderer(scene3, "cloudy", seq3.run_seed + 1).render(view)
    assert np.abs(a.astype(int) - c.astype(int)).mean() < 20


def test_mixing_parts_is_refused_in_one_line(cold_samples: Path, tmp_path: Path, capsys) -> None:
    lab = cold_samples / "saarbruecken"
    a, b = places(lab, "seq1_cloudy1"), places(lab, "seq3_cloudy1")
    with pytest.raises(UsageError, match="different lab parts") as err:
        jobs_from_places([a, b], "cloudy", None)
    assert str(a) in str(err.value) and str(b) in str(err.value)
    assert run_render(RenderRequest(tmp_path, places=[a, b], condition="cloudy")) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and "part A" in lines[0] and "part B" in lines[0]
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_a_lab_folder_gives_one_building_per_part(cold_samples: Path) -> None:
    jobs = jobs_from_places([cold_samples / "saarbruecken"], "night", None)
    assert [j.name for j in jobs] == [f"seq{n}_night1" for n in (1, 2, 3, 4)]
    assert jobs[0].plan is jobs[1].plan and jobs[2].plan is jobs[3].plan
    assert jobs[0].plan is not jobs[2].plan


def test_files_that_disagree_are_refused_with_the_offset(tmp_path: Path) -> None:
    files = synthetic_lab(tmp_path, seq1_cloudy1={}, seq2_cloudy1={"shift": (0.0, 1.0)})
    with pytest.raises(UsageError, match=r"1\.00 m apart.*force_merge"):
        jobs_from_places(files, "cloudy", None)
    jobs = jobs_from_places(files, "cloudy", None, force_merge=True)
    assert len(jobs) == 2 and jobs[0].plan is jobs[1].plan
    close = synthetic_lab(tmp_path / "b", seq1_cloudy1={}, seq2_cloudy1={"shift": (0.1, 0.1)})
    assert len(jobs_from_places(close, "cloudy", None)) == 2


def test_corridor_walls_are_straight_where_the_path_weaves(tmp_path: Path) -> None:
    (path,) = synthetic_lab(tmp_path, seq1_cloudy1={"wobble": 0.25})
    b = build([read_label_file(path)])
    assert b.rotation == pytest.approx(0.0, abs=0.02)
    plan = b.plan
    corridor = plan.labels.index("CR-A")
    # the corridor's side walls: one row each, all along its straight 10 m
    lows, highs = set(), set()
    for x in np.arange(0.5, 10.5, 0.1):
        col = plan.cell_of(x, 0.0)[1]
        rows = np.flatnonzero(plan.rooms[:, col] == corridor)
        lows.add(int(rows.min()))
        highs.add(int(rows.max()))
    assert len(lows) == 1 and len(highs) == 1


def test_the_building_turns_with_the_path(tmp_path: Path) -> None:
    (path,) = synthetic_lab(tmp_path, seq1_cloudy1={"turn_deg": 12.0})
    b = build([read_label_file(path)])
    assert math.degrees(b.rotation) == pytest.approx(12.0, abs=0.5)
    frames = b.sources[0].frames
    assert all(b.on_free_floor(f.pose) and b.label_at(f.pose) for f in frames)
    p = b.to_plan(frames[60].pose)
    assert b.to_map(p) == pytest.approx(frames[60].pose)
    assert p.y == pytest.approx(0.0, abs=0.05) and p.yaw == pytest.approx(0.0, abs=1e-5)


def test_run_one_is_the_recorded_drive(cold_samples: Path, tmp_path: Path) -> None:
    lab = cold_samples / "saarbruecken"
    sources = [places(lab, "seq3_cloudy1"), places(lab, "seq4_cloudy1")]
    done = render_sequences(
        RenderRequest(tmp_path, places=sources, condition="night", progress=False),
        renderer=_flat_renderer,
    )
    for (folder, count), source in zip(done, sources, strict=True):
        assert (folder / "localization" / "places.lst").read_bytes() == source.read_bytes()
        assert count == len(source.read_text().splitlines())


def test_other_runs_follow_the_real_path(cold_samples: Path) -> None:
    lab = cold_samples / "saarbruecken"
    sources = [places(lab, "seq3_cloudy1"), places(lab, "seq4_cloudy1")]
    first = jobs_from_places(sources, "cloudy", None, 1)
    second = jobs_from_places(sources, "cloudy", None, 2)
    b = build([read_label_file(p) for p in sources])
    for one, two in zip(first, second, strict=True):
        assert two.name.endswith("_cloudy2") and two.run_seed != one.run_seed
        assert [f.label for f in one.frames] == [f.label for f in two.frames]
        p1 = np.array([f.pose for f in one.frames])
        p2 = np.array([f.pose for f in two.frames])
        offset = np.hypot(*(p1[:, :2] - p2[:, :2]).T)
        assert offset.max() <= 0.3 + 1e-9 and np.median(offset) > 0.03
        turn = np.degrees(np.abs(np.angle(np.exp(1j * (p1[:, 2] - p2[:, 2])))))
        assert turn.max() <= 4.0 + 1e-6 and turn.max() > 1.0
        stamps = np.array([f.stamp_ns for f in two.frames])
        assert (np.diff(stamps) > 0).all() and stamps[0] > one.frames[-1].stamp_ns
        # the pace varies: intervals stretched by 0.8 to 1.25
        ratio = np.diff(stamps) / np.maximum(np.diff([f.stamp_ns for f in one.frames]), 1)
        ratio = ratio[np.diff([f.stamp_ns for f in one.frames]) > 100_000_000]
        assert 0.79 <= ratio.min() < 0.97 and 1.03 < ratio.max() <= 1.26
        # every frame on free floor, in its labelled room (door cells shared as in run 1)
        frames = [_as_cold(f) for f in two.frames]
        assert all(b.on_free_floor(f.pose) for f in frames)
        room = np.array([b.label_at(f.pose) == f.label.text for f in frames])
        assert room.mean() > 0.995


@pytest.mark.slow
def test_nearest_neighbour_across_drives_and_light(cold_samples: Path) -> None:
    """Train on the twin of Saarbruecken seq3 under cloudy light, test on seq4 at night, on
    the rooms both visit: well above always answering the corridor, well below perfect.
    Measured when written (every 6th frame to train, every 8th to test): 0.79, majority 0.59."""
    lab = cold_samples / "saarbruecken"
    seq3, seq4 = jobs_from_places(
        [places(lab, "seq3_cloudy1"), places(lab, "seq4_cloudy1")], "cloudy", None
    )
    score = nearest_neighbour(tiny_images(seq3, "cloudy", 6), tiny_images(seq4, "night", 8))
    assert score.frames >= 150
    assert score.majority + 0.05 < score.accuracy < 0.97, score


def _flat_renderer(plan, keep_free, condition, run_seed):  # type: ignore[no-untyped-def]
    import cv2

    ok, buf = cv2.imencode(".jpeg", np.full((8, 8, 3), 128, np.uint8))
    assert ok
    data = bytes(buf.tobytes())
    return lambda pose, yaw_rate: data


def _as_cold(frame):  # type: ignore[no-untyped-def]
    from streamplace.cold import ColdFrame, PlaceLabel

    return ColdFrame(0, frame.stamp_ns, frame.pose, PlaceLabel.parse(frame.label), Path(frame.name))


@pytest.mark.slow
def test_the_command_renders_a_lab_part_through_one_building(
    cold_samples: Path, tmp_path: Path
) -> None:
    import json

    from click.testing import CliRunner

    from streamplace.cli.twin import render_command
    from streamplace.cold import open_sequence

    lab = cold_samples / "saarbruecken"
    args = [
        "--places",
        str(places(lab, "seq3_cloudy1")),
        "--places",
        str(places(lab, "seq4_cloudy1")),
    ]
    args += ["--condition", "night", "--run", "2", "-o", str(tmp_path), "--max-frames", "2"]
    result = CliRunner().invoke(render_command, [*args, "--every", "200", "--no-progress"])
    assert result.exit_code == 0, result.output
    assert result.output.count("rendered 2 frames") == 2
    for name in ("seq3_night2", "seq4_night2"):
        seq = open_sequence(tmp_path / "saarbruecken" / name)
        frames = list(seq.frames())
        assert len(frames) == 2 and all(f.read_jpeg() for f in frames)
        doc = json.loads((tmp_path / "saarbruecken" / name / "twin.json").read_text())
        assert doc["run"] == 2 and len(doc["building"]) == 2
    # again without --force: refused before anything is rendered
    again = CliRunner().invoke(render_command, [*args, "--no-progress"])
    assert again.exit_code == 2 and "exists" in again.output
