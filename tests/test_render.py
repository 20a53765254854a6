"""Rendering: metric depth, projection geometry, image content, lifecycle, GL errors."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from pointnav_env import render as R
from pointnav_env.render import Renderer, RenderError, camera_pose_matrix
from pointnav_env.scenes.geometry import box_mesh
from pointnav_env.scenes.scene import Scene, SceneMetadata, SceneObject


def _wall_scene(wall_x: float = 3.0) -> Scene:
    floor = box_mesh([-5, -5, -0.05], [5, 5, 0.0], (180, 160, 120), max_cell=0.5)
    wall = box_mesh([wall_x, -5, 0.0], [wall_x + 0.2, 5, 6.0], (220, 220, 210), max_cell=0.5)
    marker = box_mesh([wall_x - 0.05, 0.95, 1.45], [wall_x, 1.05, 1.55], (255, 0, 0))
    objs = [SceneObject("floor", "floor", floor), SceneObject("wall", "wall", wall),
            SceneObject("marker", "misc", marker)]
    return Scene(objs, SceneMetadata(source="test"))


@pytest.fixture(scope="module")
def wall_scene():
    return _wall_scene()


def test_depth_facing_a_wall_matches_distance(wall_scene):
    r = Renderer(128, 128, scene=wall_scene)
    rgb, depth = r.render(1.0, 0.0, 0.0)
    assert rgb.shape == (128, 128, 3) and rgb.dtype == np.uint8
    assert depth.shape == (128, 128) and depth.dtype == np.float32
    # camera at x=1 looking along +X at the wall's face x=3: z-depth 2.0 m on the wall
    marker = (rgb[..., 0] > 100) & (rgb[..., 1] < 60)
    marker = np.pad(marker, 2)[:-4, 2:-2] | np.pad(marker, 2)[4:, 2:-2] | marker  # grow it
    marker = marker | np.roll(marker, 2, axis=1) | np.roll(marker, -2, axis=1)
    upper = depth[5:60, 10:118][~marker[5:60, 10:118]]  # above the horizon: wall only
    assert np.abs(upper - 2.0).max() < 0.01
    assert abs(depth[64, 64] - 2.0) < 0.01
    assert rgb.std() > 5  # not a constant image


def test_floor_depth_below_the_horizon(wall_scene):
    r = Renderer(128, 128, scene=wall_scene)
    _, depth = r.render(1.0, 0.0, 0.0)
    f = r.intrinsics[0, 0]
    row = 120  # a floor pixel: its ray descends by (row + 0.5 - cy) / f per metre ahead
    expected = 1.25 / ((row + 0.5 - 64) / f)
    assert abs(depth[row, 64] - min(expected, 2.0)) < 0.01


def test_marker_projects_where_the_pinhole_model_says(wall_scene):
    r = Renderer(128, 128, scene=wall_scene)
    rgb, _ = r.render(1.0, 0.0, 0.0)
    red = (rgb[..., 0] > 150) & (rgb[..., 1] < 60)
    rows, cols = np.nonzero(red)
    assert len(rows) > 0
    # the marker's centre (2.95, 1.0, 1.5): 1.95 ahead, 1.0 to the left, 0.25 above the camera
    f = r.intrinsics[0, 0]
    u = 64 - f * 1.0 / 1.95
    v = 64 - f * 0.25 / 1.95
    assert abs(cols.mean() - u) < 1.5 and abs(rows.mean() - v) < 1.5


def test_yaw_turns_the_camera_counter_clockwise(wall_scene):
    r = Renderer(64, 64, scene=wall_scene)
    _, d0 = r.render(1.0, 0.0, 0.0)
    _, d90 = r.render(1.0, 0.0, math.pi / 2)  # now facing +Y: no wall ahead
    assert abs(d0[10, 32] - 2.0) < 0.01
    assert d90[10, 32] == 0.0  # nothing above the horizon toward +Y (background)


def test_camera_pose_matrix_is_a_rotation():
    m = camera_pose_matrix(1.0, 2.0, 0.7, 1.25)
    np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(-m[:3, 2], [math.cos(0.7), math.sin(0.7), 0.0], atol=1e-12)
    np.testing.assert_allclose(m[:3, 1], [0, 0, 1.0], atol=1e-12)


def test_sizes_and_scene_switching(wall_scene):
    other = _wall_scene(4.0)
    r = Renderer(96, 64, scene=wall_scene)
    _, d = r.render(1.0, 0.0, 0.0)
    assert d.shape == (64, 96)
    r.set_scene(other)
    _, d2 = r.render(1.0, 0.0, 0.0)
    assert abs(d2[5, 48] - 3.0) < 0.01
    big = Renderer(256, 256, scene=wall_scene)
    assert big.render(1.0, 0.0, 0.0)[1].shape == (256, 256)


def test_close_is_idempotent_and_render_after_close_fails(wall_scene):
    r = Renderer(32, 32, scene=wall_scene)
    r.render(1.0, 0.0, 0.0)
    r.close()
    r.close()
    with pytest.raises(RuntimeError, match="closed"):
        r.render(1.0, 0.0, 0.0)
    # other renderers keep working (the GL context is shared)
    assert Renderer(32, 32, scene=wall_scene).render(1.0, 0.0, 0.0)[0].shape == (32, 32, 3)


def test_renderer_pickles_and_renders_after(wall_scene):
    r = Renderer(32, 32, scene=wall_scene)
    a = r.render(1.0, 0.0, 0.0)[1]
    r2 = pickle.loads(pickle.dumps(r))
    np.testing.assert_array_equal(r2.render(1.0, 0.0, 0.0)[1], a)


def test_no_scene_and_bad_arguments():
    with pytest.raises(RuntimeError, match="set_scene"):
        Renderer(16, 16).render(0, 0, 0)
    with pytest.raises(ValueError, match="positive"):
        Renderer(0, 16)
    with pytest.raises(ValueError, match="hfov"):
        Renderer(16, 16, hfov_deg=200)


def test_missing_gl_backend_says_what_to_install(monkeypatch, wall_scene):
    import pyrender

    def broken(*a, **k):
        raise OSError("libEGL.so.1: cannot open shared object file")

    monkeypatch.setattr(R._SharedGL, "renderer", None)
    monkeypatch.setattr(pyrender, "OffscreenRenderer", broken)
    with pytest.raises(RenderError, match="apt-get install"):
        Renderer(16, 16, scene=wall_scene).render(1.0, 0.0, 0.0)


def test_house_renders_realistic_views(house3, house3_navmap):
    r = Renderer(128, 128, scene=house3)
    rng = np.random.default_rng(0)
    for _ in range(5):
        p = house3_navmap.sample_navigable_point(rng)
        rgb, depth = r.render(float(p[0]), float(p[1]), float(rng.uniform(-3, 3)))
        assert rgb.std() > 3
        # indoors: every pixel sees geometry within the house (no background)
        assert (depth > 0).mean() > 0.99
        assert depth.max() < 30.0


def test_antialias_option_renders_the_same_geometry(wall_scene):
    d0 = Renderer(64, 64, scene=wall_scene).render(1.0, 0.0, 0.0)[1]
    d4 = Renderer(64, 64, scene=wall_scene, antialias=True).render(1.0, 0.0, 0.0)[1]
    assert np.abs(d0[5:25] - d4[5:25]).max() < 0.01


def test_fork_after_gl_fails_clearly_instead_of_hanging(wall_scene):
    import multiprocessing as mp

    Renderer(16, 16, scene=wall_scene).render(1.0, 0.0, 0.0)  # GL is live in this process

    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_render_in_child, args=(wall_scene, q))
    p.start()
    p.join(60)
    assert not p.is_alive()
    assert "spawn" in q.get(timeout=5)


def _render_in_child(scene, q):
    try:
        Renderer(16, 16, scene=scene).render(1.0, 0.0, 0.0)
        q.put("rendered")
    except RenderError as e:
        q.put(str(e))
