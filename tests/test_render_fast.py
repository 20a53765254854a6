"""The flat draw path (pointnav_env.gl_flat) against pyrender's own loop: the same pixels,
depth only when asked, GL uploads freed, pyrender's draw order."""

from __future__ import annotations

import numpy as np
import pytest

from pointnav_env.render import ChunkData, Renderer, draw_order, gl_resources


def _poses(scene, n: int, seed: int = 0) -> list[tuple[float, float, float]]:
    rng = np.random.default_rng(seed)
    (x0, y0, _), (x1, y1, _) = scene.bounds
    return [(float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)),
             float(rng.uniform(-np.pi, np.pi))) for _ in range(n)]


@pytest.fixture(scope="module")
def house_v2():
    from pointnav_env.scenes.house import generate_house

    return generate_house(5, world="v2")


@pytest.mark.parametrize("which", ["house3", "house_v2"])
def test_flat_engine_draws_pyrender_pixels(which, request):
    scene = request.getfixturevalue(which)
    ref = Renderer(128, 128, scene=scene, engine="pyrender")
    flat = Renderer(128, 128, scene=scene)
    assert flat.engine == "flat"
    for x, y, yaw in _poses(scene, 25):
        (rgb_ref, depth_ref), (rgb, depth) = ref.render(x, y, yaw), flat.render(x, y, yaw)
        assert np.array_equal(rgb, rgb_ref) and np.array_equal(depth, depth_ref)
        assert rgb.dtype == np.uint8 and depth.dtype == np.float32 and rgb.flags.c_contiguous
    pitched_ref = ref.render(0.0, 0.0, 0.3, pitch=0.6, height=2.0)
    pitched = flat.render(0.0, 0.0, 0.3, pitch=0.6, height=2.0)
    assert np.array_equal(pitched[0], pitched_ref[0])
    ref.close()
    flat.close()


def test_depth_is_read_only_when_asked(house3):
    r = Renderer(96, 64, scene=house3)
    rgb, depth = r.render(1.0, 1.0, 0.5, with_depth=False)
    assert depth is None and rgb.shape == (64, 96, 3)
    rgb2, depth2 = r.render(1.0, 1.0, 0.5)
    assert np.array_equal(rgb, rgb2) and depth2.shape == (64, 96) and (depth2 > 0).any()
    r.close()


def test_uploads_are_freed_on_scene_switch_and_close(house3, house_v2):
    r = Renderer(64, 64, scene=house3)
    r.render(1.0, 1.0, 0.0)
    before = gl_resources()
    r.set_scene(house_v2)
    r.render(1.0, 1.0, 0.0)
    r.set_scene(house3)
    r.render(1.0, 1.0, 0.0)
    assert gl_resources() == before  # house_v2's chunks and textures went with the switch
    r.close()
    after = gl_resources()
    assert after["gl_meshes"] < before["gl_meshes"]
    assert after["renderers_open"] == before["renderers_open"] - 1


def _chunk(name: str, center, alpha: float = 1.0) -> ChunkData:
    z3 = np.zeros((3, 3), np.float32)
    return ChunkData(name, z3, np.full((3, 4), alpha, np.float32), np.zeros((1, 3), np.int64),
                     None, 0, np.zeros((2, 2)), np.asarray(center, float), alpha != 1.0,
                     np.array([[0, 1]]), np.zeros((1, 2, 2)))


def test_draw_order_is_pyrenders():
    chunks = [_chunk("a", [5, 0, 0]), _chunk("b", [1, 0, 0]), _chunk("c", [2, 0, 0], 0.5),
              _chunk("d", [9, 0, 0], 0.5), _chunk("e", [1, 0, 0]), _chunk("f", [3, 0, 0])]
    show = np.array([True, True, True, True, True, False])
    # opaque nearest first (ties by name), then transparent farthest first; hidden skipped
    assert draw_order(chunks, show, np.zeros(3)) == [1, 4, 0, 3, 2]


def test_visible_ranges_merge_runs_in_face_order():
    from pointnav_env.render import visible_ranges

    faces = np.array([[0, 4], [4, 9], [9, 9], [9, 12], [12, 20]])
    assert visible_ranges(faces, np.array([1, 1, 1, 0, 1], bool)) == [(0, 9), (12, 20)]
    # the hidden part between two shown ones is empty, so they merge
    assert visible_ranges(faces, np.array([0, 1, 0, 1, 1], bool)) == [(4, 20)]
    assert visible_ranges(faces, np.zeros(5, bool)) == []


def test_pitched_views_cull_no_visible_geometry(house3):
    """Tilted up or down, the camera sees a wider top-down wedge than its horizontal field
    of view: culling must widen with it (both engines; checked against drawing everything)."""
    r = Renderer(64, 64, scene=house3)
    for pitch in (-0.25, 0.2, 0.29, 0.6):
        for x, y, yaw in _poses(house3, 6, seed=1):
            rgb = r.render(x, y, yaw, pitch=pitch)[0]
            r._half_fov = lambda _p: None  # draw every chunk and part
            full = r.render(x, y, yaw, pitch=pitch)[0]
            del r._half_fov
            assert np.array_equal(rgb, full), (pitch, x, y, yaw)


def test_rgb_only_env_skips_depth_and_sees_the_same(monkeypatch):
    import gymnasium as gym

    import pointnav_env  # noqa: F401

    rgb_only = gym.make("IndoPointNav-v0", split="val", num_scenes=1, sensors=("rgb",))
    both = gym.make("IndoPointNav-v0", split="val", num_scenes=1, sensors=("rgb", "depth"))
    assert not rgb_only.unwrapped.sim.depth_wanted and both.unwrapped.sim.depth_wanted
    asked = []
    original = Renderer.render

    def spy(self, *a, **k):
        asked.append(k.get("with_depth", True))
        return original(self, *a, **k)

    monkeypatch.setattr(Renderer, "render", spy)
    o1, _ = rgb_only.reset(seed=3)
    o2, _ = both.reset(seed=3)
    for a in (1, 2, 1, 3):
        assert np.array_equal(o1["rgb"], o2["rgb"])
        o1, o2 = rgb_only.step(a)[0], both.step(a)[0]
    assert asked[0::2] == [False] * 5 and asked[1::2] == [True] * 5  # one render each
    rgb_only.close()
    both.close()
