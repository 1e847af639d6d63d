"""Tests of the twin's camera renderer and lighting."""

from __future__ import annotations

import dataclasses
import warnings

import cv2
import numpy as np
import pytest
from twinlab import corridor_path, small_lab

from streamplace.cold import Pose
from streamplace.errors import UsageError
from streamplace.twin.plans.grid import OUTSIDE
from streamplace.twin.render.geometry import DOOR, FLOOR, FURNITURE, WALL, WINDOW, CameraConfig
from streamplace.twin.render.renderer import Renderer, encode_jpeg
from streamplace.twin.scene.build import Box, Scene, build_scene, plan_from_rects

CFG = CameraConfig()
CY, CX = 240, 320


@pytest.fixture(scope="module")
def scene() -> Scene:
    plan = small_lab()
    return build_scene(plan, keep_free=corridor_path(plan))


@pytest.fixture(scope="module")
def cloudy(scene: Scene) -> Renderer:
    return Renderer(scene, "cloudy", 7)


POSES = [
    Pose(1.0, 1.2, 0.0),
    Pose(2.5, 1.2, np.pi / 2),
    Pose(2.5, 4.5, -0.7),
    Pose(12.0, 1.2, np.pi),
    Pose(19.0, 1.2, 1.4),
    Pose(22.5, 1.5, 2.0),
]


def test_image_shape_and_type(cloudy: Renderer) -> None:
    img = cloudy.render(POSES[0])
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert 30 < img.mean() < 220 and img.std() > 10


def test_same_seed_same_bytes(scene: Scene) -> None:
    a = Renderer(scene, "night", 11)
    b = Renderer(build_scene(scene.plan, keep_free=scene.keep_free), "night", 11)
    for pose in POSES[:3]:
        assert encode_jpeg(a.render(pose, 0.4)) == encode_jpeg(b.render(pose, 0.4))


@pytest.mark.slow
def test_conditions_change_appearance_not_geometry(scene: Scene) -> None:
    views = {c: Renderer(scene, c, 3) for c in ("cloudy", "night", "sunny")}
    means = {c: 0.0 for c in views}
    for pose in POSES:
        geos = {c: r.geometry(pose) for c, r in views.items()}
        for c in ("night", "sunny"):
            for field in ("depth", "room", "surface", "texel"):
                np.testing.assert_array_equal(
                    getattr(geos[c], field), getattr(geos["cloudy"], field)
                )
        imgs = {c: r.render(pose) for c, r in views.items()}
        assert not np.array_equal(imgs["night"], imgs["cloudy"])
        for c in views:
            means[c] += float(imgs[c].mean()) / len(POSES)
    # Night stays clearly darker than cloudy even after the camera's auto-exposure gain.
    assert means["night"] < 0.7 * means["cloudy"]
    assert 0.6 * means["cloudy"] < 0.6 * means["sunny"] * 1.05
    # Sunny clips: facing the office's windows, far more saturated pixels than cloudy.
    window = Pose(2.5, 4.5, np.pi / 2)
    assert (views["sunny"].geometry(window).surface == WINDOW).mean() > 0.05
    sunny = views["sunny"].render(window)
    assert (sunny == 255).mean() > (views["cloudy"].render(window) == 255).mean() + 0.03


def test_night_is_noisy(scene: Scene) -> None:
    """Sensor noise relative to the signal: shade one geometry twice with different noise
    draws (the draw is keyed by the pose) and compare the difference to the image level."""
    pose, other = POSES[2], POSES[2]._replace(yaw=POSES[2].yaw + 1e-9)

    def relative_noise(condition: str) -> float:
        r = Renderer(scene, condition, 3)
        geo = r.geometry(pose)
        a = r.shade(geo, pose).astype(np.float32)
        b = r.shade(geo, other).astype(np.float32)
        a, b = a / a.mean(), b / b.mean()  # remove the per-frame exposure flicker
        return float((a - b).std() / np.sqrt(2))

    night, cloudy = relative_noise("night"), relative_noise("cloudy")
    assert night > 3 * cloudy
    assert 0.05 < night < 0.3


def test_night_auto_exposure_pulls_frames_toward_its_target(scene: Scene) -> None:
    """At night the gain follows the view (dark views are amplified, and their noise with
    them): frame means lie closer to the target than with the fixed gain, never above it by
    much, and the windows are far darker than by day but not black (they mirror the room)."""
    auto = Renderer(scene, "night", 3)
    fixed = Renderer(scene, "night", 3, light=dataclasses.replace(auto.light, target_mean=0.0))
    target = auto.light.target_mean
    a = np.array([auto.render(p).mean() for p in POSES])
    f = np.array([fixed.render(p).mean() for p in POSES])
    assert np.abs(a - target).mean() < 0.6 * np.abs(f - target).mean()
    assert (a < 1.15 * target).all()
    window = Pose(2.5, 4.5, np.pi / 2)
    geo = auto.geometry(window)
    grey = auto.shade(geo, window).mean(axis=2)
    glass, wall = grey[geo.surface == WINDOW].mean(), grey[geo.surface == WALL].mean()
    day = Renderer(scene, "cloudy", 3).shade(geo, window).mean(axis=2)[geo.surface == WINDOW]
    assert 0.15 * wall < glass < 0.5 * day.mean()


def test_wall_distance_and_projection_are_exact() -> None:
    """A camera 2 m from a wall: the centre column's depth is 2 m and the wall's foot lies at
    row cy + fy * h_c / d, as the pinhole model says."""
    plan = plan_from_rects("geo", 0.1, [("CR-A", 0, 0, 10, 4)], [])
    scene = build_scene(plan, keep_free=plan.free())  # keep it empty of furniture
    r = Renderer(scene, "cloudy", 0)
    # The east wall's face is at x = 9.9 (the wall is the last cell column).
    geo = r.geometry(Pose(7.9, 2.0, 0.0))
    assert geo.depth[200, CX] == pytest.approx(2.0, abs=1e-4)
    foot = r.camera.cy + r.camera.fy * CFG.camera_height / 2.0
    assert geo.surface[int(foot) - 2, CX] in (WALL, WINDOW)
    assert geo.surface[int(foot) + 2, CX] == FLOOR
    # Perpendicular depth is the same across a wall facing the camera (no fish-eye).
    np.testing.assert_allclose(geo.depth[200, 100:540], 2.0, atol=1e-4)
    # Turned 90 degrees left the camera faces the north wall, 1.9 m away.
    geo = r.geometry(Pose(5.0, 2.0, np.pi / 2))
    assert geo.depth[200, CX] == pytest.approx(1.9, abs=1e-4)
    # The field of view: a point 34.45 degrees right of the axis is the image's edge.
    assert np.degrees(2 * np.arctan(CFG.width / 2 / r.camera.fx)) == pytest.approx(68.9)
    assert np.degrees(2 * np.arctan(CFG.height / 2 / r.camera.fy)) == pytest.approx(54.4)


def test_furniture_occludes_the_wall_at_its_distance() -> None:
    plan = plan_from_rects("geo", 0.1, [("CR-A", 0, 0, 10, 4)], [])
    scene = build_scene(plan, keep_free=plan.free())
    # A cabinet 2.5 m ahead, 1.5 m tall: at the centre column, it hides the wall up to 1.5 m.
    shelf = Box(7.5, 1.5, 7.9, 2.5, 0.0, 1.5, 0, 0, "cabinet", False)
    with_shelf = Scene(**{**scene.__dict__, "boxes": (shelf,)})
    geo = Renderer(with_shelf, "cloudy", 0).geometry(Pose(5.0, 2.0, 0.0))
    col = geo.surface[:, CX]
    depth = geo.depth[:, CX]
    r_top = int(np.ceil(239.5 - 467.0 * 0.5 / 2.5))
    r_foot = int(239.5 + 467.0 * 1.0 / 2.5)  # where the shelf stands on the floor
    assert (col[r_top + 2 : r_foot - 1] == FURNITURE).all()
    assert (col[r_foot + 2 :] == FLOOR).all()
    assert depth[r_top + 5] == pytest.approx(2.5, abs=1e-3)
    assert col[r_top - 3] in (WALL, WINDOW) and depth[r_top - 3] == pytest.approx(4.9, abs=1e-3)
    # A desk (0.74 m, below the camera) shows its top surface, seen from above.
    desk = shelf._replace(z1=0.74, kind="desk")
    geo = Renderer(Scene(**{**scene.__dict__, "boxes": (desk,)}), "cloudy", 0).geometry(
        Pose(5.0, 2.0, 0.0)
    )
    front_top = 239.5 + 467.0 * (1.0 - 0.74) / 2.5
    far_top = 239.5 + 467.0 * (1.0 - 0.74) / 2.9
    assert geo.surface[int(front_top) + 3, CX] == FURNITURE
    assert geo.surface[int((front_top + far_top) / 2), CX] == FURNITURE  # the desk top
    assert geo.depth[int((front_top + far_top) / 2), CX] == pytest.approx(2.5, abs=1e-3)
    assert geo.surface[int(far_top) - 3, CX] in (WALL, WINDOW)


def test_a_box_behind_the_camera_at_its_height_is_not_drawn_and_warns_nothing() -> None:
    """A wall cabinet whose underside is at the camera's height and whose back face passes
    through the camera: every ray leaves it at distance 0 (0 / 0 rows), and it is behind."""
    plan = plan_from_rects("geo", 0.1, [("CR-A", 0, 0, 10, 4)], [])
    scene = build_scene(plan, keep_free=plan.free())
    pose = Pose(5.0, 2.0, 0.0)
    cabinet = Box(3.0, 1.0, 5.0, 3.0, CFG.camera_height, 2.0, 0, 0, "cabinet", False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        geo = Renderer(Scene(**{**scene.__dict__, "boxes": (cabinet,)}), "cloudy", 0).geometry(pose)
    bare = Renderer(scene, "cloudy", 0).geometry(pose)
    assert (geo.surface == bare.surface).all()
    assert (geo.depth == bare.depth).all()


def test_view_through_a_doorway_shows_the_next_room(scene: Scene, cloudy: Renderer) -> None:
    """From the corridor, looking through the open door of 2PO1 (on the path, so open), the
    pixels in the doorway belong to 2PO1 and look like 2PO1's wall, not the corridor's."""
    plan = scene.plan
    office, corridor = plan.labels.index("2PO1-A"), plan.labels.index("CR-A")
    pose = Pose(2.5, 0.6, np.pi / 2)
    geo = cloudy.geometry(pose)
    img = cloudy.render(pose).astype(np.float32)
    centre = geo.room[150:330, 300:340]
    assert (centre == office).mean() > 0.9
    assert (geo.room[150:330, :40] == corridor).mean() > 0.9  # beside the door: corridor wall
    walls = geo.surface == WALL
    off_px = img[(geo.room == office) & walls]
    cor_px = img[(geo.room == corridor) & walls]
    off_albedo = scene.textures[scene.looks[office].wall].reshape(-1, 3).mean(axis=0)
    cor_albedo = scene.textures[scene.looks[corridor].wall].reshape(-1, 3).mean(axis=0)

    def chroma(c: np.ndarray) -> np.ndarray:
        return c / c.sum()

    seen = chroma(off_px.mean(axis=0))
    assert np.abs(seen - chroma(off_albedo)).sum() < np.abs(seen - chroma(cor_albedo)).sum()
    assert (
        np.abs(chroma(cor_px.mean(axis=0)) - chroma(cor_albedo)).sum()
        < np.abs(chroma(cor_px.mean(axis=0)) - chroma(off_albedo)).sum()
    )


def test_closed_doors_and_moved_objects_vary_by_run(scene: Scene) -> None:
    runs = [Renderer(scene, "cloudy", s) for s in range(6)]
    closed = [len(r.changes.closed) for r in runs]
    assert len(set(closed)) > 1  # some runs close doors others leave open
    moved = [tuple(b for b in r.changes.boxes if b.movable) for r in runs]
    assert len(set(moved)) == len(moved)
    people = [sum(b.kind == "person" for b in r.changes.boxes) for r in runs]
    assert max(people) >= 1
    fixed = [tuple(b for b in r.changes.boxes if not b.movable) for r in runs]
    assert len(set(fixed)) == 1  # desks, shelves and stairs stay where they are
    # The door on the path is never closed.
    for r in runs:
        geo = r.geometry(Pose(2.5, 0.6, np.pi / 2))
        assert geo.surface[240, CX] not in (DOOR,)
        assert geo.depth[240, CX] > 3.0


def test_people_and_moved_objects_stay_off_the_path(scene: Scene) -> None:
    plan = scene.plan
    for seed in range(5):
        for box in Renderer(scene, "cloudy", seed).changes.boxes:
            if box.movable:
                i0, j0 = plan.cell_of(box.x0, box.y0)
                i1, j1 = plan.cell_of(box.x1, box.y1)
                assert not scene.keep_free[i0 : i1 + 1, j0 : j1 + 1].any(), box
                assert box.room != OUTSIDE


def test_motion_blur_smears_horizontally(cloudy: Renderer) -> None:
    pose = POSES[2]
    still = cloudy.render(pose)
    turning = cloudy.render(pose, yaw_rate=-0.6)
    # pixels swept while the shutter is open
    length = round(0.6 * CFG.exposure_s * cloudy.camera.fx)
    assert length >= 8
    np.testing.assert_array_equal(turning, cv2.blur(still, (length, 1)))

    def dx(a: np.ndarray) -> float:
        return float(np.abs(np.diff(a.astype(np.float32), axis=1)).mean())

    assert dx(turning) < 0.6 * dx(still)
    assert np.array_equal(cloudy.render(pose, yaw_rate=0.01), cloudy.render(pose))


def test_jpeg_is_cold_like(cloudy: Renderer) -> None:
    img = cloudy.render(POSES[0])
    data = encode_jpeg(img)
    assert data[:2] == b"\xff\xd8"
    assert 15_000 < len(data) < 150_000
    back = cv2.cvtColor(
        cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB
    )
    assert back.shape == img.shape
    assert np.abs(back.astype(np.int16) - img).mean() < 6  # RGB order kept (cv2 is BGR)


def test_unknown_condition_is_a_usage_error(scene: Scene) -> None:
    with pytest.raises(UsageError, match="foggy"):
        Renderer(scene, "foggy", 0)
