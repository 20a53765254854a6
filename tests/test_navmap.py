"""Navigability and geodesics on hand-built floors with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from pointnav_env.navmap import NavMap, UnreachableError
from pointnav_env.scenes.geometry import box_mesh


def _nav(*boxes, resolution=0.05, radius=0.1):
    floor = box_mesh([0, 0, -0.05], [10, 10, 0.0], (200, 200, 200))
    mesh = trimesh.util.concatenate([floor, *[box_mesh(lo, hi, (90, 90, 90)) for lo, hi in boxes]])
    return NavMap.from_mesh(mesh, resolution=resolution, agent_radius=radius, floor_z=0.0)


@pytest.fixture(scope="module")
def open_floor():
    return _nav()


@pytest.fixture(scope="module")
def wall_floor():
    # a wall across the middle from y=0 to y=7 (x in [4.95, 5.05]): a detour via its end
    return _nav(([4.95, 0.0, 0.0], [5.05, 7.0, 2.5]))


def test_open_floor_geodesic_is_euclidean(open_floor):
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = rng.uniform(0.5, 9.5, 2), rng.uniform(0.5, 9.5, 2)
        d = np.linalg.norm(a - b)
        g = open_floor.geodesic_distance(a, b)
        assert abs(g - d) <= 0.015 * d + 0.03, (a, b, g, d)


def test_detour_around_a_wall(wall_floor):
    a, b = np.array([3.0, 3.0]), np.array([7.0, 3.0])
    # shortest path: up to the wall's end (5, 7) plus clearance, then down: taut string
    corner = np.array([5.0, 7.05 + 0.1])
    expected = np.linalg.norm(a - corner) + np.linalg.norm(corner - b)
    g = wall_floor.geodesic_distance(a, b)
    assert g == pytest.approx(expected, rel=0.03)
    path = wall_floor.shortest_path(a, b)
    np.testing.assert_allclose(path[0], a)
    np.testing.assert_allclose(path[-1], b)
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert length == pytest.approx(g, rel=0.04)
    for p, q in zip(path[:-1], path[1:], strict=False):
        assert wall_floor.line_navigable(p, q)
    assert path[:, 1].max() > 7.0  # it goes round the end of the wall


def test_agent_radius_keeps_clear_of_walls(wall_floor):
    assert not wall_floor.is_navigable([5.0 - 0.05 - 0.06, 3.0])  # 6 cm from the wall face
    assert wall_floor.is_navigable([5.0 - 0.05 - 0.2, 3.0])
    wide = _nav(([4.95, 0.0, 0.0], [5.05, 7.0, 2.5]), radius=0.4)
    assert not wide.is_navigable([5.0 - 0.05 - 0.3, 3.0])


def test_unreachable_points_and_islands():
    nav = _nav(([4.95, -1.0, 0.0], [5.05, 11.0, 2.5]))  # a wall splitting the floor in two
    a, b = np.array([2.0, 5.0]), np.array([8.0, 5.0])
    assert math.isinf(nav.geodesic_distance(a, b))
    with pytest.raises(UnreachableError, match="no navigable path"):
        nav.shortest_path(a, b)
    assert len(nav.island_list) == 2
    assert nav.island_list[0].area >= nav.island_list[1].area
    assert nav.island_of(a) != nav.island_of(b) and nav.island_of(a) > 0
    assert nav.island_of([20.0, 20.0]) == 0  # off the map
    assert math.isinf(nav.geodesic_distance([20.0, 20.0], b))


def test_sampling_is_navigable_and_seeded(open_floor):
    rng1, rng2 = np.random.default_rng(5), np.random.default_rng(5)
    pts1 = [open_floor.sample_navigable_point(rng1) for _ in range(50)]
    pts2 = [open_floor.sample_navigable_point(rng2) for _ in range(50)]
    np.testing.assert_array_equal(pts1, pts2)
    assert all(open_floor.is_navigable(p) for p in pts1)


def test_distance_field_is_cached_and_consistent(open_floor):
    goal = np.array([5.0, 5.0])
    f1 = open_floor.distance_field(goal)
    assert open_floor.distance_field(goal) is f1
    r, c = open_floor.grid.world_to_cell(np.array([8.0, 5.0]))
    assert f1[r, c] == pytest.approx(3.0, abs=0.05)
    assert np.isinf(f1[0, 0])  # margin outside the floor
