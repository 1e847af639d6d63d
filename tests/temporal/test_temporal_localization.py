"""Monte Carlo localization on a training map (streamplace.temporal.localization): it holds
the room through a run of wrong frames (as sure as the right ones) where odometry says the
robot has not left, which a filter over rooms alone follows; its smoother, trajectories
drawn backward, knows where the drive began; it is reproducible from its seed, keeps only
the ancestry it is still asked for, and refuses bad settings and maps by name."""

from __future__ import annotations

import math

import numpy as np
import pytest

from streamplace.errors import ConfigError, UsageError
from streamplace.temporal import uniform_stay
from streamplace.temporal.bayes import forward_step
from streamplace.temporal.islands import Islands, drive_seed, typical_path
from streamplace.temporal.localization import (
    LocalizationConfig,
    Localizer,
    OdometryPose,
    PlaceMap,
    place_maps,
)

#: A corridor 30 m long along x: rooms 0, 1 and 2, 10 m each; a map pose every 0.1 m.
XS = np.arange(0.0, 30.0, 0.1)
ROOM_OF = (XS // 10).astype(np.int64)
MAP = PlaceMap("corridor", np.c_[XS, np.zeros_like(XS), np.zeros_like(XS)], ROOM_OF)
PRIOR = np.full(3, 1 / 3)
#: The frames where the classifier says room 2 at 10:1 although the robot is in room 1.
WRONG = range(140, 160)
WRONG_RATIO = 2.0


def drive_frames(n: int = 280) -> tuple[list[OdometryPose], list[np.ndarray], np.ndarray]:
    """A drive down the corridor at 0.1 m a frame, its odometry in a frame rotated by 1 rad
    and shifted (the odometry's own origin), with a likelihood right at 3:1 but for
    :data:`WRONG`."""
    angle, origin = 1.0, (5.0, -2.0)
    odom, liks, truth = [], [], []
    for t in range(n):
        x = 0.1 * t
        odom.append(
            OdometryPose(origin[0] + math.cos(angle) * x, origin[1] + math.sin(angle) * x, angle)
        )
        room = int(x // 10)
        lik = np.ones(3)
        lik[2 if t in WRONG else room] = WRONG_RATIO if t in WRONG else 2.0
        liks.append(lik)
        truth.append(room)
    return odom, liks, np.array(truth)


def run(name: str = "corridor/seq1"):  # type: ignore[no-untyped-def]
    config = LocalizationConfig()
    odom, liks, truth = drive_frames()
    loc = Localizer(MAP, 3, PRIOR, config, drive_seed(config.seed, name), True)
    beliefs = np.array([loc.step(o, lik) for o, lik in zip(odom, liks, strict=True)])
    return loc, beliefs, truth


def test_odometry_holds_the_room_through_a_run_of_confident_wrong_frames() -> None:
    _, beliefs, truth = run()
    decided = beliefs.argmax(axis=1)
    run_of_errors = list(WRONG)
    # the classifier is wrong on every frame of the run; the particles were placed in room 1
    # by then, and the odometry says the robot is still there
    assert (decided[run_of_errors] == 1).mean() >= 0.9
    assert (decided[100:] == truth[100:]).mean() >= 0.95
    np.testing.assert_allclose(beliefs.sum(axis=1), 1.0)


def test_a_filter_over_rooms_alone_follows_the_same_run_of_wrong_frames() -> None:
    # the same likelihoods through the plain HMM (stay 0.95): the run is a room change there
    _, liks, _ = drive_frames()
    trans = uniform_stay(3, 0.95, step_seconds=1.0)
    belief = trans.prior
    decided = []
    for t, lik in enumerate(liks):
        belief, _ = forward_step(belief, None if t == 0 else trans.at(1.0), trans.prior, lik)
        decided.append(int(belief.argmax()))
    assert sum(decided[t] == 2 for t in WRONG) > len(WRONG) / 2


def test_the_same_seed_and_drive_give_the_same_answers_and_another_drive_other_draws() -> None:
    _, a, _ = run()
    _, b, _ = run()
    np.testing.assert_array_equal(a, b)
    _, c, _ = run(name="corridor/seq2")
    assert not np.array_equal(a, c)


def test_the_smoother_knows_where_the_drive_began_which_the_filter_did_not() -> None:
    loc, beliefs, truth = run()
    marginals, path = typical_path(loc.backward(loc.last_weights, 100), 3)
    assert marginals.shape == beliefs.shape and path.shape == (beliefs.shape[0],)
    # the rooms of 100 trajectories drawn backward through the particles
    np.testing.assert_allclose(marginals * 100, np.round(marginals * 100), atol=1e-9)
    np.testing.assert_allclose(marginals.sum(axis=1), 1.0)
    # at the start the particles are anywhere on the map; the later frames place them
    assert beliefs[0].max() < 0.6
    assert (marginals[:20].argmax(axis=1) == truth[:20]).all()
    assert marginals[:20, 0].min() >= 0.9
    # the path is one drawn trajectory: a room its step's particles held
    assert all(beliefs[t, r] > 0 for t, r in enumerate(path))
    assert all(marginals[t, r] > 0 for t, r in enumerate(path))


def test_a_localizer_that_does_not_keep_forgets_what_it_is_not_asked_for() -> None:
    odom, liks, _ = drive_frames()
    loc = Localizer(MAP, 3, PRIOR, LocalizationConfig(), drive_seed(0, "d"), False)
    for t, (o, lik) in enumerate(zip(odom, liks, strict=True)):
        loc.step(o, lik)
        loc.forget(max(0, t - 4))
        assert len(loc.rooms) == len(loc.parents) <= 5
    window = loc.trace(loc.steps - 1, loc.last_weights)
    assert window.shape == (5, 3)


def islands_run(config: LocalizationConfig, name: str = "corridor/seq1") -> Islands:
    odom, liks, _ = drive_frames()
    islands = Islands(MAP, 3, PRIOR, config, name, True)
    for o, lik in zip(odom, liks, strict=True):
        islands.step(o, lik)
    return islands


def test_drawn_particles_are_proposals_weighed_by_the_relocation_s_chance() -> None:
    # the same draws with relocation = inject (drawn particles weigh what moved ones do) and
    # with the default: only the weights differ, by the importance weights' ratio
    odom, _, _ = drive_frames(2)
    kept = []
    for relocation in (LocalizationConfig.inject, LocalizationConfig.relocation):
        loc = Localizer(
            MAP, 3, PRIOR, LocalizationConfig(relocation=relocation), drive_seed(0, "d"), True
        )
        for o in odom:
            loc.step(o, None)
        kept.append(loc.states[-1])
    (xy, yaw, even, _), (xy2, yaw2, weighed, _) = kept
    np.testing.assert_array_equal(xy, xy2)
    np.testing.assert_array_equal(yaw, yaw2)
    factor = weighed / even  # each particle's importance weight, up to their sum
    drawn = factor < factor.max() * 0.5
    c = LocalizationConfig()
    assert 0 < drawn.sum() < 0.01 * drawn.size  # about inject of them
    ratio = (c.relocation / c.inject) / ((1 - c.relocation) / (1 - c.inject))
    np.testing.assert_allclose(factor[drawn] / factor[~drawn][0], ratio)
    np.testing.assert_allclose(factor[~drawn], factor[~drawn][0])


@pytest.mark.parametrize(("inject", "relocation"), [(0.0, 0.0), (1.0, 0.0005)])
def test_drawing_none_or_all_of_the_particles_still_answers(
    inject: float, relocation: float
) -> None:
    # no relocation and no proposals, or every particle a proposal each frame
    odom, liks, _ = drive_frames(20)
    config = LocalizationConfig(inject=inject, relocation=relocation)
    loc = Localizer(MAP, 3, PRIOR, config, drive_seed(0, "d"), True)
    beliefs = np.array([loc.step(o, lik) for o, lik in zip(odom, liks, strict=True)])
    assert np.isfinite(beliefs).all()
    np.testing.assert_allclose(beliefs.sum(axis=1), 1.0)
    marginals, _ = typical_path(loc.backward(loc.last_weights, 10), 3)
    np.testing.assert_allclose(marginals.sum(axis=1), 1.0)


def standing_before_a_wrong_view(relocation: float, seed: int, ratio: float) -> int:
    """The frames a robot standing in room 1, after driving there, takes to be believed in
    room 2 by frames that say room 2 at ``ratio``:1."""
    odom, liks, _ = drive_frames(140)
    still = 60
    loc = Localizer(
        MAP, 3, PRIOR, LocalizationConfig(relocation=relocation), drive_seed(seed, "d"), False
    )
    frames = [*zip(odom, liks, strict=True)] + [(odom[-1], np.array([1.0, 1.0, ratio]))] * still
    decided = np.array([loc.step(o, lik).argmax() for o, lik in frames])[140:]
    assert (decided == 2).any(), "the frames never moved the belief"
    return int(np.flatnonzero(decided == 2)[0])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_rarer_relocation_holds_the_room_longer_and_still_gives_way(seed: int) -> None:
    # a run of confident frames pointing elsewhere: the particles drawn there weigh what
    # the robot's being moved there is worth, so the track holds longer, and yields at last
    inject = LocalizationConfig.inject
    for ratio in (10.0, 3.0):
        as_drawn = standing_before_a_wrong_view(inject, seed, ratio)
        rare = standing_before_a_wrong_view(LocalizationConfig.relocation, seed, ratio)
        assert as_drawn < rare < 40


def test_one_island_is_the_single_filter_draw_for_draw() -> None:
    # a golden pinned before islands stored no count: it replays as one island
    loc, beliefs, _ = run()
    odom, liks, _ = drive_frames()
    island = Islands(MAP, 3, PRIOR, LocalizationConfig(islands=1), "corridor/seq1", True)
    alone = np.array([island.step(o, lik) for o, lik in zip(odom, liks, strict=True)])
    np.testing.assert_array_equal(alone, beliefs)
    last = loc.steps - 1
    np.testing.assert_array_equal(island.trace(last), loc.trace(last, loc.last_weights))
    marginals, path = island.smoothed()
    expected, expected_path = typical_path(loc.backward(loc.last_weights, 100), 3)
    np.testing.assert_array_equal(marginals, expected)
    np.testing.assert_array_equal(path, expected_path)


def test_islands_are_independent_filters_and_answer_their_mean() -> None:
    config = LocalizationConfig(islands=3)
    odom, liks, _ = drive_frames()
    islands = Islands(MAP, 3, PRIOR, config, "corridor/seq1", False)
    alone = [
        Localizer(MAP, 3, PRIOR, config, drive_seed(config.seed, "corridor/seq1", i), False)
        for i in range(3)
    ]
    for t, (o, lik) in enumerate(zip(odom, liks, strict=True)):
        mean = islands.step(o, lik)
        each = [a.step(o, lik) for a in alone]
        np.testing.assert_allclose(mean, np.mean(each, axis=0), rtol=0, atol=1e-15)
        if t == 0:  # each island drew its own start
            assert not np.array_equal(each[0], each[1])
            assert not np.array_equal(each[1], each[2])
    window = islands.trace(islands.steps - 1, islands.steps - 3)
    expected = np.mean([a.trace(a.steps - 1, a.last_weights, a.steps - 3) for a in alone], axis=0)
    np.testing.assert_allclose(window, expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize(("paths", "drawn"), [(100, 100), (2, 3), (7, 7)])
def test_the_islands_smoother_shares_its_trajectories_out(paths: int, drawn: int) -> None:
    config = LocalizationConfig(islands=3, backward_paths=paths, particles=300)
    marginals, path = islands_run(config).smoothed()
    # counts of ``drawn`` trajectories: each island draws its share, and at least one
    np.testing.assert_allclose(marginals * drawn, np.round(marginals * drawn), atol=1e-9)
    np.testing.assert_allclose(marginals.sum(axis=1), 1.0)
    assert all(marginals[t, r] > 0 for t, r in enumerate(path))


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"islands": 0}, "islands"),
        ({"islands": 1.5}, "islands"),
        ({"islands": True}, "islands"),
        ({"backward_paths": 0}, "backward_paths"),
        ({"particles": 1}, "particles"),
        ({"particles": 2.5}, "particles"),
        ({"particles": True}, "particles"),
        ({"evidence_weight": 1.5}, "evidence_weight"),
        ({"inject": -0.1}, "inject"),
        ({"relocation": 1.5}, "relocation"),
        ({"relocation": math.nan}, "relocation"),
        ({"relocation": 0.0}, "relocation"),  # particles drawn that nothing weighs
        ({"inject": 0.0}, "relocation"),  # a relocation the filter never proposes
        ({"map_sigma": 0.0}, "map_sigma"),
        ({"turn_noise": math.nan}, "turn_noise"),
        ({"position_noise": -1.0}, "position_noise"),
    ],
)
def test_a_bad_setting_is_refused_naming_it(changes, field) -> None:
    with pytest.raises(ConfigError) as err:
        LocalizationConfig(**changes)
    assert err.value.fields == (field,)


@pytest.mark.parametrize(
    ("poses", "rooms", "says"),
    [
        (np.zeros((3, 2)), np.zeros(3), "poses must be (M, 3)"),
        (np.zeros((0, 3)), np.zeros(0), "poses must be (M, 3)"),
        (np.array([[0.0, math.nan, 0.0]]), np.zeros(1), "NaN"),
        (np.zeros((3, 3)), np.zeros(2), "2 rooms for 3 poses"),
        (np.zeros((2, 3)), np.array([0.5, 1.0]), "not an index"),
        (np.zeros((2, 3)), np.array([-1, 1]), "not an index"),
    ],
)
def test_a_bad_map_is_refused(poses, rooms, says) -> None:
    with pytest.raises(UsageError, match="place map of lab") as err:
        PlaceMap("lab", poses, rooms)
    assert says in str(err.value)


def test_a_map_room_beyond_the_model_s_rooms_is_refused() -> None:
    with pytest.raises(UsageError, match="beyond the model's 2 rooms"):
        Localizer(MAP, 2, np.full(2, 0.5), LocalizationConfig(), drive_seed(0, "d"), False)


def test_place_maps_split_rows_by_lab_in_order() -> None:
    poses = np.arange(12.0).reshape(4, 3)
    maps = place_maps(["b", "a", "b", "a"], poses, np.array([0, 1, 2, 3]))
    assert [m.lab for m in maps] == ["a", "b"]
    np.testing.assert_array_equal(maps[0].poses, poses[[1, 3]])
    np.testing.assert_array_equal(maps[1].rooms, [0, 2])
    distance, rooms = maps[1].nearest(np.array([[6.0, 7.0], [0.0, 1.2]]))
    np.testing.assert_allclose(distance, [0.0, 0.2])
    np.testing.assert_array_equal(rooms, [2, 0])
