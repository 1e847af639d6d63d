"""The replay localized on the model's map: a model trained on logs with map poses of their
own holds one map per lab, in its file; a drive of that lab with odometry is localized (its
answers are the particles', the lag and smoothing path-space ones), named in the summary;
without localization, or without a map, the replay filters over rooms as before."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from builders import small_config
from replaylab import ROOMS, ROUTE, STEP_NS, T0, room_jpeg

from streamplace.classifier.configs import DBNConfig
from streamplace.classifier.modelfile import load_model, save_model
from streamplace.classifier.training import train_model
from streamplace.cold import PlaceLabel, Pose
from streamplace.logs import FrameRecord, SequenceMeta, create_log
from streamplace.replay import ReplayConfig, Summary, replay, run_replay
from streamplace.temporal.localization import LocalizationConfig


def write_mapped_log(path: Path, drives: list[tuple[str, int, int]]) -> Path:
    """Drives along ROUTE whose map poses are their own: 1 m and 0.5 m off the odometry's
    origin (as COLD's localization is to its wheel odometry)."""
    with create_log(path) as writer:
        for name, seed, start in drives:
            rng = np.random.default_rng(seed)
            frames = [
                FrameRecord(
                    start + i * STEP_NS,
                    room_jpeg(room, i, rng),
                    Pose(1.0 + 0.1 * i, 0.5, 0.0),
                    PlaceLabel.parse(ROOMS[room]),
                    f"t{i}.jpeg",
                )
                for i, room in enumerate(ROUTE)
            ]
            odometry = [(start + i * STEP_NS, Pose(0.1 * i, 0.0, 0.0)) for i in range(len(ROUTE))]
            meta = SequenceMeta("COLD twin", "saarbruecken", name, "cloudy", "A", "test")
            writer.add_sequence(meta, frames, odometry)
    return path


@pytest.fixture(scope="module")
def mapped(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """(a test log of two drives, a model with a map, the same model without one)."""
    root = tmp_path_factory.mktemp("mapped")
    train = write_mapped_log(root / "train.mcap", [("seq1_cloudy1", 1, T0)])
    test = write_mapped_log(
        root / "test.mcap",
        [("seq1_cloudy2", 2, T0 + 3_600 * 10**9), ("seq1_cloudy3", 3, T0 + 7_200 * 10**9)],
    )
    model = root / "model.safetensors"
    train_model([train], model, small_config(DBNConfig(layers=(32, 16), epochs=(5, 5), seed=0)))
    bare = root / "bare.safetensors"
    save_model(replace(load_model(model), place_maps=()), bare)
    return test, model, bare


class Keep(Summary):
    def __init__(self) -> None:
        super().__init__()
        self.filtered: dict[int, np.ndarray] = {}
        self.lagged_: dict[int, np.ndarray] = {}
        self.smoothed_: dict[int, np.ndarray] = {}

    def frame(self, result) -> None:  # type: ignore[no-untyped-def]
        super().frame(result)
        self.filtered[result.frame] = result.belief

    def lagged(self, result) -> None:  # type: ignore[no-untyped-def]
        super().lagged(result)
        self.lagged_[result.frame] = result.belief

    def smoothed(self, result) -> None:  # type: ignore[no-untyped-def]
        super().smoothed(result)
        for i, b in zip(result.indices, result.beliefs, strict=True):
            self.smoothed_[int(i)] = b


def test_train_stores_one_map_of_the_lab_of_its_labelled_poses(mapped) -> None:
    _, model_path, _ = mapped
    model = load_model(model_path)
    (lab_map,) = model.place_maps
    assert lab_map.lab == "saarbruecken"
    np.testing.assert_allclose(lab_map.poses[:, 0], [1.0 + 0.1 * i for i in range(len(ROUTE))])
    np.testing.assert_allclose(lab_map.poses[:, 1:], [[0.5, 0.0]] * len(ROUTE))
    rooms = [model.labels.index(PlaceLabel.parse(ROOMS[r]).room) for r in ROUTE]
    np.testing.assert_array_equal(lab_map.rooms, rooms)


def test_a_drive_with_a_map_and_odometry_is_localized_and_named(mapped) -> None:
    log, model, _ = mapped
    _, figures = run_replay([log], model, ReplayConfig(lag=0.0))
    assert figures["localization"]["maps"] == ["saarbruecken"]
    assert figures["localization"]["drives"] == [
        "saarbruecken/seq1_cloudy2",
        "saarbruecken/seq1_cloudy3",
    ]
    assert figures["localization"]["settings"]["particles"] == 3000


def test_lag_zero_answers_each_frame_with_its_filtered_belief(mapped) -> None:
    log, model, _ = mapped
    keep = Keep()
    replay([log], model, [keep], ReplayConfig(lag=0.0, smooth=True))
    assert keep.lagged_.keys() == keep.filtered.keys() == keep.smoothed_.keys()
    for i, belief in keep.filtered.items():
        np.testing.assert_allclose(keep.lagged_[i], belief)
    # the smoothed beliefs are the rooms of 100 trajectories drawn backward
    for belief in keep.smoothed_.values():
        np.testing.assert_allclose(belief * 100, np.round(belief * 100), atol=1e-9)
        np.testing.assert_allclose(belief.sum(), 1.0)


def test_a_lag_longer_than_the_drive_answers_from_its_last_particles(mapped) -> None:
    log, model, _ = mapped
    order: list[int] = []

    class Order(Keep):
        def frame(self, result) -> None:  # type: ignore[no-untyped-def]
            super().frame(result)
            order.append(-1)

        def lagged(self, result) -> None:  # type: ignore[no-untyped-def]
            super().lagged(result)
            order.append(result.frame)

    keep = Order()
    replay([log], model, [keep], ReplayConfig(lag=1e6))
    # every answer of a drive comes after its last frame, the last one its filtered belief
    first_drive = order[: order.index(0) + len(ROUTE)]
    assert first_drive[: len(ROUTE)] == [-1] * len(ROUTE)
    last = len(ROUTE) - 1
    np.testing.assert_allclose(keep.lagged_[last], keep.filtered[last])
    assert any(
        not np.allclose(keep.lagged_[i], keep.filtered[i]) for i in range(last)
    )  # the earlier ones from the ancestry, which knows the later frames


def test_the_same_replay_gives_the_same_answers(mapped) -> None:
    log, model, _ = mapped
    a, b = Keep(), Keep()
    replay([log], model, [a], ReplayConfig(lag=2.0))
    replay([log], model, [b], ReplayConfig(lag=2.0))
    for i in a.filtered:
        np.testing.assert_array_equal(a.filtered[i], b.filtered[i])
        np.testing.assert_array_equal(a.lagged_[i], b.lagged_[i])


def test_without_localization_or_without_a_map_the_replay_filters_over_rooms(mapped) -> None:
    log, model, bare = mapped
    off, unmapped = Keep(), Keep()
    report = replay([log], model, [off], ReplayConfig(lag=1.0, localization=None))
    assert report.figures["localization"]["drives"] == []
    assert report.figures["localization"]["settings"] is None
    report = replay([log], bare, [unmapped], ReplayConfig(lag=1.0))
    assert report.figures["localization"]["drives"] == []
    assert report.figures["localization"]["maps"] == []
    for i in off.filtered:
        np.testing.assert_array_equal(off.filtered[i], unmapped.filtered[i])
        np.testing.assert_array_equal(off.lagged_[i], unmapped.lagged_[i])
    localized = Keep()
    replay([log], model, [localized], ReplayConfig(lag=1.0))
    assert any(not np.array_equal(localized.filtered[i], off.filtered[i]) for i in off.filtered)


def test_two_workers_give_the_serial_answers(mapped, tmp_path: Path) -> None:
    # each drive's generator is seeded by its name, not by the process that replays it
    from streamplace.replay import Parallel, ReplayRun

    log, model, _ = mapped
    second = tmp_path / "second.mcap"
    second.write_bytes(log.read_bytes())
    serial, parallel = Keep(), Keep()
    config = ReplayConfig(lag=2.0, smooth=True)
    replay([log, second], model, [serial], config)
    replay([log, second], model, [parallel], config, run=ReplayRun(Parallel(jobs=2)))
    assert serial.filtered.keys() == parallel.filtered.keys()
    for i in serial.filtered:
        np.testing.assert_array_equal(serial.filtered[i], parallel.filtered[i])
        np.testing.assert_array_equal(serial.lagged_[i], parallel.lagged_[i])
        np.testing.assert_array_equal(serial.smoothed_[i], parallel.smoothed_[i])


def test_a_new_golden_pins_the_localization_and_older_ones_replay_as_pinned(
    tmp_path: Path,
) -> None:
    import json

    from streamplace.evaluate.check import config_from, write_golden

    recordings = Path(__file__).resolve().parents[2] / "recordings"
    golden = tmp_path / "gap.golden.json"
    write_golden(recordings / "twin3-gap.mcap", recordings / "model.safetensors", golden)
    doc = json.loads(golden.read_text())
    assert doc["settings"]["localization"]["particles"] == 3000
    pinned = config_from(doc, {}).localization
    assert pinned is not None and pinned.islands == LocalizationConfig().islands == 3
    assert pinned.relocation == LocalizationConfig().relocation < pinned.inject
    del doc["settings"]["localization"]["relocation"]  # pinned before it: drawn as moved
    pinned = config_from(doc, {}).localization
    assert pinned is not None and pinned.relocation == pinned.inject and pinned.islands == 3
    del doc["settings"]["localization"]["islands"]  # as pinned before islands: one
    pinned = config_from(doc, {}).localization
    assert pinned is not None and pinned.islands == 1
    del doc["settings"]["localization"]  # as goldens were pinned before the localization
    assert config_from(doc, {}).localization is None


def test_a_golden_pinned_before_the_relocation_checks_clean(tmp_path: Path) -> None:
    # pinned when drawn particles weighed as moved ones (relocation = inject), and stating
    # no relocation: it replays as pinned, and its settings compare as replayed
    import json

    from streamplace.evaluate.check import check, write_golden

    recordings = Path(__file__).resolve().parents[2] / "recordings"
    clip, model = recordings / "twin3-doorway-in.mcap", recordings / "model.safetensors"
    golden = tmp_path / "doorway.golden.json"
    as_drawn = LocalizationConfig(relocation=LocalizationConfig.inject)
    write_golden(clip, model, golden, {"localization": as_drawn})
    doc = json.loads(golden.read_text())
    assert doc["settings"]["localization"]["relocation"] == LocalizationConfig.inject
    del doc["settings"]["localization"]["relocation"]
    golden.write_text(json.dumps(doc))
    assert check(clip, model, golden).changes == ()


def test_the_replay_command_sets_particles_and_islands_and_refuses_them_unlocalized() -> None:
    from streamplace.cli.replay import ReplayRequest
    from streamplace.errors import ConfigError, UsageError

    log, model = Path("drive.mcap"), Path("model.safetensors")
    given = ReplayRequest((log,), model, particles=500, islands=2).config().localization
    assert given == LocalizationConfig(particles=500, islands=2)
    assert ReplayRequest((log,), model).config().localization == LocalizationConfig()
    for name in ("particles", "islands"):
        with pytest.raises(UsageError, match="no effect with --no-localize") as err:
            ReplayRequest((log,), model, localize=False, **{name: 2})  # type: ignore[arg-type]
        assert err.value.fields == (name,)
    with pytest.raises(ConfigError, match="islands must be an integer of at least 1"):
        ReplayRequest((log,), model, islands=0).config()
