"""Procedural houses: determinism, floor-plan invariants, reachability, furniture overlaps."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from pointnav_env.navmap import NavMap
from pointnav_env.scenes.floorplan import FloorPlanError, FloorPlanParams, generate_floor_plan
from pointnav_env.scenes.house import HouseParams, generate_house
from pointnav_env.scenes.scene import STRUCTURE_CATEGORIES

SEEDS = range(12)


def _geometry_signature(scene):
    return [(o.name, o.mesh.vertices.tobytes(), o.mesh.visual.vertex_colors.tobytes())
            for o in scene.objects]


def test_same_seed_same_house_and_maps(house3, house3_navmap):
    again = generate_house(3)
    assert _geometry_signature(again) == _geometry_signature(house3)
    nav = NavMap.from_mesh(again.combined_mesh(), floor_z=0.0)
    np.testing.assert_array_equal(nav.navigable, house3_navmap.navigable)
    np.testing.assert_array_equal(nav.topdown.layout_classes(),
                                  house3_navmap.topdown.layout_classes())


def test_different_seeds_different_houses():
    a, b = generate_house(1), generate_house(2)
    assert [r.name for r in a.rooms] != [r.name for r in b.rooms] or not np.allclose(
        a.bounds, b.bounds)


@pytest.mark.parametrize("seed", SEEDS)
def test_floor_plan_tiles_footprint_and_connects_rooms(seed):
    plan = generate_floor_plan(np.random.default_rng(seed))
    p = FloorPlanParams()
    assert p.num_rooms_range[0] <= len(plan.rooms) <= p.num_rooms_range[1] + 1  # + corridor
    # rooms never overlap
    for a, b in itertools.combinations(plan.rooms, 2):
        ox = min(a.rect.x1, b.rect.x1) - max(a.rect.x0, b.rect.x0)
        oy = min(a.rect.y1, b.rect.y1) - max(a.rect.y0, b.rect.y0)
        assert ox <= 1e-6 or oy <= 1e-6, (a.name, b.name)
    # rooms fill the footprint, except one cut corner at most
    assert plan.area <= plan.footprint.area + 1e-6
    assert plan.area >= 0.7 * plan.footprint.area
    # doorways connect every room (graph search over doors)
    reached, frontier = {plan.rooms[0].name}, [plan.rooms[0].name]
    while frontier:
        cur = frontier.pop()
        for d in plan.doors:
            for x, y in ((d.a, d.b), (d.b, d.a)):
                if x == cur and y is not None and y not in reached:
                    reached.add(y)
                    frontier.append(y)
    assert reached == {r.name for r in plan.rooms}
    for d in plan.doors:
        assert 0.8 <= d.width <= 1.0


def test_house_sizes_span_gibson_like_range():
    areas, rooms = [], []
    for seed in range(60):
        plan = generate_floor_plan(np.random.default_rng(seed))
        areas.append(plan.area)
        rooms.append(len(plan.rooms))
    assert 45 <= min(areas) and max(areas) <= 310
    assert 90 <= np.median(areas) <= 150
    assert 3 <= min(rooms) and max(rooms) <= 11 and 4 <= np.median(rooms) <= 7


@pytest.mark.parametrize("seed", range(6))
def test_every_room_reachable_and_one_big_island(seed):
    scene = generate_house(seed)
    nav = NavMap.from_mesh(scene.combined_mesh(), floor_z=0.0)
    main = nav.island_list[0]
    assert main.area >= 0.9 * nav.navigable_area, [i.area for i in nav.island_list[:4]]
    for room in scene.rooms:
        mask = np.zeros(nav.grid.shape, bool)
        r0, c0 = nav.grid.world_to_cell(np.array([room.x0, room.y1]))
        r1, c1 = nav.grid.world_to_cell(np.array([room.x1, room.y0]))
        mask[max(r0, 0):r1 + 1, max(c0, 0):c1 + 1] = True
        in_main = (nav.islands[mask] == 1).sum() * nav.grid.resolution ** 2
        assert in_main >= 0.3 * room.area, (seed, room.name, in_main, room.area)


@pytest.mark.parametrize("seed", range(8))
def test_furniture_inside_rooms_and_not_overlapping(seed):
    scene = generate_house(seed)
    furniture = [o for o in scene.objects if o.category not in STRUCTURE_CATEGORIES]
    assert len(furniture) >= 2 * len(scene.rooms) - 3
    rooms = {r.name: r for r in scene.rooms}
    tol = 1e-3
    for o in furniture:
        (x0, y0, z0), (x1, y1, _) = o.mesh.bounds
        r = rooms[o.room]
        assert r.x0 - tol <= x0 and x1 <= r.x1 + tol and r.y0 - tol <= y0 and y1 <= r.y1 + tol, (
            o.name
        )
        assert abs(z0) < 1e-6, o.name
    for a, b in itertools.combinations(furniture, 2):
        (ax0, ay0, _), (ax1, ay1, _) = a.mesh.bounds
        (bx0, by0, _), (bx1, by1, _) = b.mesh.bounds
        overlap = min(ax1, bx1) - max(ax0, bx0), min(ay1, by1) - max(ay0, by0)
        assert overlap[0] <= tol or overlap[1] <= tol, (a.name, b.name)


def test_rooms_have_types_materials_and_lights(house3):
    types = {r.room_type for r in house3.rooms}
    assert {"living_room", "bathroom"} <= types
    assert len(house3.lights) >= len(house3.rooms)
    floors = house3.by_category("floor")
    assert all(o.texture is not None for o in floors)
    assert len({o.texture.name.split(":")[1] for o in floors}) >= 2  # wood, tile, carpet...
    h = house3.metadata.params["wall_height"]
    assert 2.4 <= h <= 3.0
    assert house3.bounds[1, 2] == pytest.approx(h, abs=0.01)


def test_walls_have_thickness_and_doorways_are_open(house3, house3_navmap):
    nav = house3_navmap
    for d in house3.doorways:
        assert nav.is_navigable(d.center), d
    t = house3.metadata.params["interior_wall_thickness"]
    assert 0.10 <= t <= 0.15


def test_impossible_parameters_raise_clear_errors():
    with pytest.raises(FloorPlanError, match="rooms"):
        FloorPlanParams(area_range=(20.0, 30.0), num_rooms_range=(8, 10))
    with pytest.raises(ValueError, match="wall_height"):
        HouseParams(wall_height=(1.0, 1.5))


def test_house_with_sweet_home_catalog_builds_and_renders(tmp_path):
    import os

    from pointnav_env.render import Renderer
    from pointnav_env.scenes.sweethome import SweetHomeCatalog

    if not SweetHomeCatalog.available():
        if os.environ.get("CI"):
            pytest.fail("CI must install sweethome3d-furniture (scripts/install.sh does)")
        pytest.skip("Sweet Home 3D catalog not installed")
    cat = SweetHomeCatalog.open(cache_dir=tmp_path)
    params = HouseParams(furnish=dataclasses.replace(HouseParams().furnish, catalog_prob=1.0))
    scene = generate_house(4, params, catalog=cat)
    catalog_objects = [o for o in scene.objects if o.source != "procedural"]
    assert len(catalog_objects) >= 3
    assert len(scene.metadata.licenses) >= 1
    assert all(r.creator and r.license for r in scene.metadata.licenses)
    assert {r.asset for r in scene.metadata.licenses} <= {o.source for o in catalog_objects}
    nav = NavMap.from_mesh(scene.combined_mesh(), floor_z=0.0)
    assert nav.island_list[0].area >= 0.9 * nav.navigable_area
    r = Renderer(64, 64, scene=scene)
    obj = catalog_objects[0]
    cx, cy = obj.mesh.bounds.mean(axis=0)[:2]
    p = nav.sample_navigable_point(np.random.default_rng(0), island=1)
    rgb, depth = r.render(float(p[0]), float(p[1]), float(np.arctan2(cy - p[1], cx - p[0])))
    assert rgb.std() > 3 and (depth > 0).mean() > 0.99


def test_window_as_wide_as_its_wall_span_does_not_crash():
    """Seed 10008 draws a window exactly as wide as its span (lo == hi up to rounding), which
    made numpy's uniform raise "high - low < 0"."""
    scene = generate_house(10008, catalog=None)
    assert len(scene.combined_mesh().faces) > 1000


@pytest.mark.slow
def test_many_seeds_build():
    """A property sweep: every one of 400 procedural houses builds (the generator's draws
    must never produce an empty range)."""
    for seed in range(10_000, 10_400):
        scene = generate_house(seed, catalog=None)
        lo, hi = scene.combined_mesh().bounds
        assert len(scene.rooms) >= 1 and hi[2] - lo[2] > 2.0, seed  # rooms, walls standing
