"""Top-down layers on hand-built geometry whose answer is known cell by cell."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from pointnav_env.conventions import FREE, OCCUPIED, UNKNOWN, GridSpec
from pointnav_env.scenes.geometry import box_mesh
from pointnav_env.topdown import NoFloorError, compute_topdown, detect_floor_height


def _floor(x0=0.0, y0=0.0, x1=6.0, y1=6.0):
    return box_mesh([x0, y0, -0.05], [x1, y1, 0.0], (200, 200, 200))


def _table(cx, cy, w=1.2, d=0.8, h=0.75, leg=0.05):
    parts = [
        box_mesh([cx - w / 2, cy - d / 2, h - 0.04], [cx + w / 2, cy + d / 2, h], (150, 100, 60))
    ]
    for sx in (-1, 1):
        for sy in (-1, 1):
            lx, ly = cx + sx * (w / 2 - leg / 2), cy + sy * (d / 2 - leg / 2)
            parts.append(
                box_mesh(
                    [lx - leg / 2, ly - leg / 2, 0.0],
                    [lx + leg / 2, ly + leg / 2, h - 0.04],
                    (150, 100, 60),
                )
            )
    return parts


def _maps(meshes, res=0.025):
    mesh = trimesh.util.concatenate(meshes)
    grid = GridSpec(x_min=0.0, y_max=6.0, resolution=res, shape=(int(6 / res), int(6 / res)))
    return compute_topdown(mesh, grid, floor_z=0.0), grid


def _at(layer, grid, x, y):
    r, c = grid.world_to_cell(np.array([x, y]))
    return layer[r, c]


def test_table_legs_and_floor_under_the_top_occupied():
    maps, grid = _maps([_floor(), *_table(3.0, 3.0)])
    layout = maps.layout_classes()
    # legs at the corners (0.575 / 0.375 from the centre) are occupied in every layer
    for sx in (-1, 1):
        for sy in (-1, 1):
            x, y = 3.0 + sx * 0.575, 3.0 + sy * 0.375
            assert _at(layout, grid, x, y) == OCCUPIED
            assert _at(maps.obstacle, grid, x, y)
    # under the top, between the legs: the 1.5 m body band sees the top at 0.75 m, so the
    # floor there is occupied in the layout too (OccAnt's ground truth; one definition)
    for x, y in [(3.0, 3.0), (2.6, 2.8), (3.4, 3.2)]:
        assert _at(layout, grid, x, y) == OCCUPIED
        assert _at(maps.obstacle, grid, x, y)
    # the table top spans 3.0 +- 0.6 by 3.0 +- 0.4: just outside it the floor is free
    for x, y in [(3.0 + 0.65, 3.0), (3.0, 3.0 - 0.45)]:
        assert _at(layout, grid, x, y) == FREE
    # a table is low: it does not block the view
    assert not maps.view_blocking.any()
    # open floor away from the table is free in every layer
    assert _at(layout, grid, 1.0, 1.0) == FREE and not _at(maps.obstacle, grid, 1.0, 1.0)
    # outside the floor nothing is known
    assert maps.layout_classes()[0, 0] == FREE  # the floor covers the whole grid here


def test_solid_interiors_are_occupied_and_tall_things_block_the_view():
    wall = box_mesh([2.0, 0.5, 0.0], [2.15, 5.5, 2.6], (220, 220, 220))  # 15 cm thick wall
    cabinet = box_mesh([4.0, 4.0, 0.0], [5.5, 5.0, 2.0], (120, 80, 40))  # wardrobe
    sofa = box_mesh([4.0, 1.0, 0.0], [5.5, 1.9, 0.8], (90, 90, 120))  # low box
    maps, grid = _maps([_floor(), wall, cabinet, sofa])
    layout = maps.layout_classes()
    for x, y in [(2.075, 3.0), (4.75, 4.5), (4.75, 1.45)]:  # the middle of each solid
        assert _at(layout, grid, x, y) == OCCUPIED
        assert _at(maps.obstacle, grid, x, y)
    assert _at(maps.view_blocking, grid, 2.075, 3.0)
    assert _at(maps.view_blocking, grid, 4.75, 4.5)
    assert not _at(maps.view_blocking, grid, 4.75, 1.45)  # the sofa is below camera height
    assert _at(layout, grid, 1.0, 3.0) == FREE


def test_unknown_where_there_is_no_floor():
    maps, grid = _maps([_floor(0.0, 0.0, 3.0, 6.0)])
    assert _at(maps.layout_classes(), grid, 4.5, 3.0) == UNKNOWN
    assert _at(maps.layout_classes(), grid, 1.5, 3.0) == FREE


def test_overhead_geometry_does_not_block():
    shelf = box_mesh([1.0, 1.0, 1.7], [2.0, 2.0, 1.8], (100, 100, 100))  # above the body band
    maps, grid = _maps([_floor(), shelf])
    assert not _at(maps.obstacle, grid, 1.5, 1.5)
    assert _at(maps.free, grid, 1.5, 1.5)
    assert _at(maps.layout_classes(), grid, 1.5, 1.5) == FREE


def test_floor_height_detection_and_no_floor_error():
    raised = _floor()
    raised.apply_translation([0, 0, 0.37])
    assert detect_floor_height(trimesh.util.concatenate([raised, *_table(3, 3)])) == pytest.approx(
        0.37
    )
    wall_only = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 0, 1]], [[0, 1, 2]])
    with pytest.raises(NoFloorError, match="up axis"):
        detect_floor_height(wall_only)
