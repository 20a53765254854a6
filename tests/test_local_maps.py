"""Egocentric local maps on hand-built scenes whose answer is known cell by cell.

Local-map cell (r, c) has its centre at forward = (128 - r - 0.5) * 0.025 and
left = (64 - c - 0.5) * 0.025 in the agent frame; :func:`_cell` inverts that.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import trimesh

from pointnav_env.conventions import FREE, OCCUPIED, UNKNOWN, GridSpec, local_map_grid
from pointnav_env.conventions import LOCAL_MAP_RESOLUTION as RES
from pointnav_env.conventions import LOCAL_MAP_SIZE as N
from pointnav_env.local_maps import (
    amodal_local_map,
    crop_egocentric,
    visibility_mask,
    visible_local_map,
)
from pointnav_env.render import Renderer
from pointnav_env.scenes.geometry import box_mesh
from pointnav_env.scenes.scene import Scene, SceneMetadata, SceneObject
from pointnav_env.topdown import TopDownMaps, compute_topdown

GREY = (200, 200, 200)
Q = RES / 4  # a quarter cell: faces off cell boundaries and centres rasterise unambiguously


def _cell(forward: float, left: float) -> tuple[int, int]:
    """The local-map cell (row, col) holding the agent-frame point (forward, left), m."""
    return int(math.floor(N - forward / RES)), int(math.floor(N / 2 - left / RES))


def _floor(x0=0.0, y0=0.0, x1=8.0, y1=8.0):
    return box_mesh([x0, y0, -0.05], [x1, y1, 0.0], GREY)


def _box(x0, y0, x1, y1, h):
    return box_mesh([x0, y0, 0.0], [x1, y1, h], (120, 90, 60))


def _table(cx, cy, w, d, h=0.75, leg=0.05):
    """A table top (w along x, d along y) at height h on four legs at its corners."""
    parts = [box_mesh([cx - w / 2, cy - d / 2, h - 0.04], [cx + w / 2, cy + d / 2, h],
                      (150, 100, 60))]
    for sx in (-1, 1):
        for sy in (-1, 1):
            lx, ly = cx + sx * (w / 2 - leg / 2), cy + sy * (d / 2 - leg / 2)
            parts.append(_box(lx - leg / 2, ly - leg / 2, lx + leg / 2, ly + leg / 2, h - 0.04))
    return parts


def _maps(meshes, size=8.0) -> TopDownMaps:
    grid = GridSpec(x_min=0.0, y_max=size, resolution=RES, shape=(int(size / RES),) * 2)
    return compute_topdown(trimesh.util.concatenate(meshes), grid, floor_z=0.0)


def _grow(mask: np.ndarray, k: int) -> np.ndarray:
    """Cells within k cells (Chebyshev) of ``mask``."""
    return cv2.dilate(mask.astype(np.uint8), np.ones((2 * k + 1, 2 * k + 1), np.uint8)) > 0


def _amodal(maps: TopDownMaps, pose, **kw) -> np.ndarray:
    return amodal_local_map(maps.layout_classes(), maps.view_blocking, maps.grid, pose, **kw)


# --- crop_egocentric -----------------------------------------------------------------------

def _check_crop(layer, grid, pose, fill):
    """Compare with sampling ``layer`` at ``local_map_grid(pose)``; return the mismatch
    fraction after checking that every mismatch lies on a cell boundary (a tie)."""
    out = crop_egocentric(layer, grid, pose, fill=fill)
    assert out.shape == (N, N) and out.dtype == layer.dtype
    xy = local_map_grid(pose)
    rc = grid.world_to_cell(xy)
    inside = grid.contains(rc)
    ref = np.full((N, N), fill, layer.dtype)
    ref[inside] = layer[rc[inside][:, 0], rc[inside][:, 1]]
    bad = out != ref
    u = (xy[..., 0] - grid.x_min) / grid.resolution  # continuous cell coordinates
    v = (grid.y_max - xy[..., 1]) / grid.resolution
    tie = np.minimum(np.abs(u - np.round(u)), np.abs(v - np.round(v))) < 2e-3
    assert not (bad & ~tie).any()
    return bad.mean()


YAWS = [0.0, math.pi / 2, math.pi, -math.pi / 2, 0.3, -1.1, 2.5, -2.9, 1e-7]


@pytest.mark.parametrize("yaw", YAWS)
def test_crop_agrees_with_sampling_at_local_map_grid(yaw):
    rng = np.random.default_rng(int(abs(yaw) * 1000))
    grid = GridSpec(x_min=-1.3, y_max=7.7, resolution=RES, shape=(300, 260))
    layer = rng.integers(0, 256, grid.shape).astype(np.uint8)
    for _ in range(6):  # poses inside, near the edges and partly off the layer
        pose = (rng.uniform(-2.0, 6.0), rng.uniform(-1.0, 8.5), yaw)
        assert _check_crop(layer, grid, pose, fill=7) < 0.005


def test_crop_on_grid_aligned_poses_and_bool_layers():
    grid = GridSpec(x_min=0.0, y_max=8.0, resolution=RES, shape=(320, 320))
    layer = np.random.default_rng(1).random(grid.shape) < 0.3
    # agents on cell corners: every sample falls on a cell centre
    for pose in [(4.0, 4.0, 0.0), (4.0, 4.0, math.pi / 2), (2.0, 2.0, -math.pi / 2),
                 (4.0, 4.0, math.pi), (4.0, 4.0, math.radians(45))]:
        assert _check_crop(layer, grid, pose, fill=False) < 0.005
    # an agent on a cell centre facing along an axis: half the samples are ties
    _check_crop(layer, grid, (3.0125, 5.0, math.pi), fill=False)


def test_crop_frame_ahead_is_up_and_left_is_left():
    grid = GridSpec(x_min=0.0, y_max=8.0, resolution=RES, shape=(320, 320))
    layer = np.zeros(grid.shape, np.uint8)
    r, c = grid.world_to_cell(np.array([5.0, 4.5]))  # 1 m ahead, 0.5 m left of (4, 4) yaw 0
    layer[r, c] = 1
    out = crop_egocentric(layer, grid, (4.0, 4.0, 0.0))
    assert np.argwhere(out).tolist() == [list(_cell(1.0125, 0.4875))]  # the cell's centre
    # facing +Y, the same point is 1 m to the right and 0.5 m ahead
    out = crop_egocentric(layer, grid, (4.0, 4.0, math.pi / 2))
    assert np.argwhere(out).tolist() == [list(_cell(0.4875, -1.0125))]


def test_crop_rejects_a_layer_off_its_grid():
    grid = GridSpec(x_min=0.0, y_max=8.0, resolution=RES, shape=(320, 320))
    with pytest.raises(ValueError, match="does not match"):
        crop_egocentric(np.zeros((10, 10), np.uint8), grid, (1.0, 1.0, 0.0))


# --- visibility_mask -----------------------------------------------------------------------

def _angle_cell(angle_deg: float, dist: float) -> tuple[int, int]:
    a = math.radians(angle_deg)  # positive = to the left of the heading
    return _cell(dist * math.cos(a), dist * math.sin(a))


def test_open_wedge_is_120_degrees_wide():
    mask = visibility_mask(np.zeros((N, N), bool))
    for side in (1, -1):  # 65 deg cells 1.4 m or more away are 5 cells off the wedge
        for dist in (1.4, 1.55, 1.7):
            assert mask[_angle_cell(side * 55, dist)]
            assert not mask[_angle_cell(side * 65, dist)]
        assert mask[_angle_cell(side * 30, 3.0)]
    assert mask[0].all() and mask[:, 64].all()  # the far edge, the axis
    assert not mask[127, 0] and not mask[127, 127]  # the bottom corners
    wedge = 1 - 2 * (0.5 * 64 * 64 / math.tan(math.radians(60))) / N ** 2  # 0.856
    assert wedge < mask.mean() < wedge + 0.04  # plus the dilation seam


def test_rays_stop_at_and_include_the_first_blocking_cell():
    blocking = np.zeros((N, N), bool)
    blocking[60, 30:100] = True  # a one-cell wall 1.7 m ahead
    mask = visibility_mask(blocking, dilate_cells=0)
    assert mask[60, 40:90].all()  # the wall's face is labelled
    assert not mask[:59, 40:90].any()  # nothing behind it
    assert mask[61:120, 58:70].all()
    dil = visibility_mask(blocking, dilate_cells=3)
    assert dil[57, 40:90].all() and not dil[:56, 40:90].any()  # dilation reaches 3 cells


def test_a_diagonal_one_cell_line_blocks_every_ray():
    blocking = np.zeros((N, N), bool)
    idx = np.arange(20, 108)
    blocking[idx, idx] = True  # 8-connected diagonal: a marcher could slip between corners
    blocking[idx, N - 1 - idx] = True
    mask = visibility_mask(blocking, dilate_cells=0)
    assert not mask[:15, 40:88].any()


# --- amodal_local_map ----------------------------------------------------------------------

def test_table_occupies_the_floor_under_its_top_and_hides_nothing():
    # agent at (1, 4) facing +X; a 0.8 x 1.2 m table centred 1 m ahead: its top spans
    # forward 0.6-1.4 m, left -0.6-0.6 m
    maps = _maps([_floor(), *_table(2.0, 4.0, w=0.8, d=1.2)])
    local = _amodal(maps, (1.0, 4.0, 0.0))
    for fwd in (0.625, 1.375):  # leg centres: 0.375 m before / after the table's centre
        for left in (-0.575, 0.575):
            assert local[_cell(fwd, left)] == OCCUPIED
    for fwd, left in [(1.0, 0.0), (0.8, 0.3), (1.2, -0.3), (0.7, -0.45)]:
        assert local[_cell(fwd, left)] == OCCUPIED  # under the top: the agent's body hits it
    assert local[_cell(0.5, 0.0)] == FREE  # in front of the table
    assert local[_cell(2.5, 0.0)] == FREE  # beyond the table: the table hides nothing
    for r, c in np.argwhere(local == OCCUPIED):  # nothing but the table is occupied
        f, l = (N - r - 0.5) * 0.025, (N / 2 - c - 0.5) * 0.025
        assert 0.6 - 0.05 <= f <= 1.4 + 0.05 and abs(l) <= 0.6 + 0.05


@pytest.fixture(scope="module")
def occluders() -> TopDownMaps:
    """Agent at (5, 5); 1 m east a wall, 1 m north a low sofa, 1 m west a wardrobe."""
    return _maps([_floor(0, 0, 10, 10),
                  box_mesh([6.0, 4.2, 0.0], [6.15, 5.8, 2.6], GREY),  # wall
                  _box(4.4, 6.0, 5.6, 6.9, 0.8),  # sofa
                  _box(3.4, 4.5, 4.0, 5.5, 2.0)], size=10.0)  # wardrobe


def test_walls_hide_what_is_behind_them(occluders):
    local = _amodal(occluders, (5.0, 5.0, 0.0))
    assert local[_cell(1.05, 0.0)] == OCCUPIED  # the wall's face
    for fwd in (1.3, 1.6, 2.0, 3.0):
        for left in (-0.4, 0.0, 0.4):
            assert local[_cell(fwd, left)] == UNKNOWN
    assert local[_cell(0.5, 0.0)] == FREE
    assert local[_cell(2.0, 1.6)] == FREE  # past the wall's end (at 58 deg) the view is open


def test_a_low_sofa_hides_nothing(occluders):
    local = _amodal(occluders, (5.0, 5.0, math.pi / 2))
    assert local[_cell(1.4, 0.0)] == OCCUPIED  # the sofa
    for fwd in (2.0, 2.4, 3.0):
        for left in (-0.4, 0.0, 0.4):
            assert local[_cell(fwd, left)] == FREE  # the floor beyond it


def test_a_wardrobe_hides_what_is_behind_it(occluders):
    local = _amodal(occluders, (5.0, 5.0, math.pi))
    assert local[_cell(1.05, 0.0)] == OCCUPIED
    for fwd in (1.4, 2.0, 3.0):
        for left in (-0.2, 0.0, 0.2):
            assert local[_cell(fwd, left)] == UNKNOWN
    assert local[_cell(0.5, 0.0)] == FREE


def test_outside_the_wedge_is_unknown_inside_labelled():
    maps = _maps([_floor()])  # open floor reaching past the map on every side
    local = _amodal(maps, (1.5, 4.0, 0.0))
    for side in (1, -1):
        for dist in (1.4, 1.55, 1.7):
            assert local[_angle_cell(side * 55, dist)] == FREE
            assert local[_angle_cell(side * 65, dist)] == UNKNOWN
        assert local[_angle_cell(side * 50, 0.8)] == FREE
    assert local[_cell(0.3, 1.4)] == UNKNOWN and local[_cell(0.3, -1.4)] == UNKNOWN
    assert set(np.unique(local)) == {UNKNOWN, FREE}


def test_unknown_where_there_is_no_floor():
    maps = _maps([_floor(0, 0, 3.0, 8.0)])
    local = _amodal(maps, (1.0, 4.0, 0.0))  # the floor ends 2 m ahead
    assert local[_cell(1.5, 0.0)] == FREE and local[_cell(2.5, 0.0)] == UNKNOWN


@pytest.fixture(scope="module")
def symmetric_room() -> TopDownMaps:
    """Walls round an 8 m room, low and tall boxes, all 4-fold symmetric about (4, 4)."""
    parts = [_floor()]
    quarter = [(-3.5, -3.5, 3.5, -3.35, 2.6),  # the south wall, relative to (4, 4)
               (1.0, 0.3, 1.5, 0.9, 0.8),  # a low box
               (1.5, -1.9, 2.0, -1.2, 2.0)]  # a tall box
    quarter = [(x0 + Q, y0 + Q, x1 + Q, y1 + Q, h) for x0, y0, x1, y1, h in quarter]
    quarter_turn = np.array([[0.0, -1.0], [1.0, 0.0]])
    for x0, y0, x1, y1, h in quarter:
        for k in range(4):
            p = np.array([[x0, y0], [x1, y1]]) @ np.linalg.matrix_power(quarter_turn, k).T + 4.0
            lo, hi = p.min(0), p.max(0)
            parts.append(box_mesh([lo[0], lo[1], 0.0], [hi[0], hi[1], h], GREY))
    return _maps(parts)


def test_turning_by_90_degrees_turns_the_map(symmetric_room):
    maps = [_amodal(symmetric_room, (4.0, 4.0, k * math.pi / 2)) for k in range(4)]
    assert (maps[0] == OCCUPIED).sum() > 200 and (maps[0] == UNKNOWN).sum() > 2000
    for m in maps[1:]:
        assert (m != maps[0]).mean() < 0.005
    # a quarter turn off the symmetry gives a different map
    assert (_amodal(symmetric_room, (4.0, 4.0, math.pi / 4)) != maps[0]).mean() > 0.05


def test_mirror_scene_gives_a_mirrored_map_and_left_is_left():
    # boxes mirrored about the agent's heading line y = 4: the map is left-right symmetric
    sym = _maps([_floor(), _box(5.0 + Q, 4.5 + Q, 5.5 + Q, 5.0 + Q, 2.0),
                 _box(5.0 + Q, 3.0 - Q, 5.5 + Q, 3.5 - Q, 2.0),
                 _box(6.0 + Q, 3.6 + Q, 6.4 + Q, 4.4 - Q, 0.5)])
    local = _amodal(sym, (4.0, 4.0, 0.0))
    assert (local != local[:, ::-1]).mean() < 0.005
    # one box on the agent's left (+Y when facing +X): occupied columns lie left of centre
    one = _maps([_floor(), _box(5.0, 4.5, 5.5, 5.0, 2.0)])
    occ = np.argwhere(_amodal(one, (4.0, 4.0, 0.0)) == OCCUPIED)
    assert len(occ) > 0 and occ[:, 1].max() < 64
    assert occ[:, 0].min() >= _cell(1.5, 0)[0] - 1 and occ[:, 0].max() <= _cell(1.0, 0)[0] + 1


def test_turning_scene_and_agent_together_changes_little():
    # the same room rotated by 30 deg about the agent, with the agent turned by 30 deg
    meshes = [_floor(), box_mesh([5.2, 2.5, 0.0], [5.35, 5.5, 2.6], GREY),
              *_table(4.7, 3.6, 0.6, 0.9), _box(4.6, 4.6, 5.0, 5.2, 0.8)]
    base = _maps(meshes)
    turn = trimesh.transformations.rotation_matrix(math.radians(30), [0, 0, 1], [4.0, 4.0, 0.0])
    rotated = [m.copy().apply_transform(turn) for m in meshes]
    rot = _maps(rotated)
    a = _amodal(base, (4.0, 4.0, 0.0))
    b = _amodal(rot, (4.0, 4.0, math.radians(30)))
    assert (a == OCCUPIED).sum() > 300
    assert (a == b).mean() > 0.97  # rasterising rotated faces moves them by a cell at most
    for cls in (OCCUPIED, FREE, UNKNOWN):
        assert _grow(b == cls, 1)[a == cls].mean() > 0.99
        assert _grow(a == cls, 1)[b == cls].mean() > 0.99


# --- visible_local_map ---------------------------------------------------------------------

def _floor_depth(h: int, w: int, hfov_deg: float = 90.0, cam: float = 1.25,
                 plane: float = 0.0, far: float = 8.0) -> np.ndarray:
    """Exact z-depth of a horizontal plane at height ``plane`` (0 = the floor) seen by a
    level pinhole camera ``cam`` m above the floor; 0 where the plane is not seen."""
    f = (w / 2) / math.tan(math.radians(hfov_deg) / 2)
    down = (np.arange(h) + 0.5 - h / 2) / f  # descent per metre ahead, per row
    drop = cam - plane
    with np.errstate(divide="ignore"):
        d = np.where(down * drop > 0, drop / down, 0.0)
    d = np.where(d <= far, d, 0.0)
    return np.repeat(d[:, None], w, axis=1).astype(np.float32)


def test_flat_floor_gives_free_where_it_is_seen_and_nothing_else():
    depth = _floor_depth(256, 256)
    local = visible_local_map(depth)
    assert not (local == OCCUPIED).any()
    fwd, left = np.moveaxis(local_map_grid(None), -1, 0)
    d_min = 1.25 / ((255.5 - 128) / 128)  # the nearest floor the bottom row sees, ~1.25 m
    seen = (fwd >= d_min) & (np.abs(left) <= fwd)  # 90 deg: |left| <= forward
    grown = (fwd >= d_min - 2.5 * RES) & (np.abs(left) <= fwd + 2.5 * RES)
    assert not (local[~grown] != UNKNOWN).any()  # nothing outside what the camera sees
    core = (fwd >= d_min + 2 * RES) & (np.abs(left) <= fwd - 3 * RES) & (fwd <= 3.0)
    assert (local[core] == FREE).all()
    assert (local[seen] == FREE).mean() > 0.97
    # at 128 px the far floor is sampled every ~5 cells: the near part is still solid
    coarse = visible_local_map(_floor_depth(128, 128))
    near = core & (fwd <= 2.0)
    assert not (coarse == OCCUPIED).any() and (coarse[near] == FREE).all()


def test_height_band_and_max_depth():
    # a plane 1 m above the floor (inside the 0.2-1.5 m band): all occupied
    table = visible_local_map(_floor_depth(128, 128, plane=1.0, far=2.5))
    assert (table == OCCUPIED).sum() > 500 and not (table == FREE).any()
    # a ceiling at 2.4 m is above the band: ignored
    ceiling = visible_local_map(_floor_depth(128, 128, plane=2.4))
    assert (ceiling == UNKNOWN).all()
    # max_depth drops the far floor
    near = visible_local_map(_floor_depth(256, 256), max_depth=2.0)
    fwd = local_map_grid(None)[..., 0]
    assert (near == FREE).any() and not (near[fwd > 2.0 + 2 * RES] != UNKNOWN).any()
    # empty or invalid depth: nothing known
    assert (visible_local_map(np.zeros((64, 64), np.float32)) == UNKNOWN).all()
    assert (visible_local_map(np.full((64, 64), np.nan, np.float32)) == UNKNOWN).all()


def _wall_scene() -> Scene:
    """Agent at (1, 0) facing +X: a wall 2 m ahead, a 0.5 m box 1.5 m ahead, 0.5 m left."""
    objs = [SceneObject("floor", "floor", box_mesh([-5, -5, -0.05], [5, 5, 0.0], (180, 160, 120),
                                                   max_cell=0.5)),
            SceneObject("wall", "wall", box_mesh([3.0, -5, 0.0], [3.2, 5, 2.6], (220, 220, 210),
                                                 max_cell=0.5), blocks_view=True),
            SceneObject("box", "misc", box_mesh([2.5, 0.4, 0.0], [2.7, 0.6, 0.5], (90, 60, 40)))]
    return Scene(objs, SceneMetadata(source="test"))


@pytest.fixture(scope="module")
def wall_view():
    scene = _wall_scene()
    renderer = Renderer(128, 128, hfov_deg=90.0, scene=scene)
    _, depth = renderer.render(1.0, 0.0, 0.0)
    yield scene, renderer, depth
    renderer.close()


def test_intrinsics_match_the_projection(wall_view):
    _, renderer, _ = wall_view
    K = renderer.intrinsics
    assert K[0, 0] == pytest.approx(64.0 / math.tan(math.radians(45)))
    assert K[1, 1] == K[0, 0] and (K[0, 2], K[1, 2]) == (64.0, 64.0)
    # one synthetic point: 2 m ahead, 0.5 m left, 0.75 m above the floor, through K
    depth = np.zeros((128, 128), np.float32)
    u = int(K[0, 2] - K[0, 0] * 0.5 / 2.0)  # the pixel whose ray passes nearest the point
    v = int(K[1, 2] - K[1, 1] * (0.75 - 1.25) / 2.0)
    depth[v, u] = 2.0
    local = visible_local_map(depth, dilate_cells=0)
    (r, c), = np.argwhere(local == OCCUPIED)
    assert abs(r - _cell(2.0, 0.5)[0]) <= 1 and abs(c - _cell(2.0, 0.5)[1]) <= 1


def test_rendered_wall_two_metres_ahead(wall_view):
    _, _, depth = wall_view
    local = visible_local_map(depth)
    assert _cell(2.0, 0.0)[0] in (47, 48)
    for c in range(40, 89):  # the wall crosses every central column near row 48
        assert (local[47:50, c] == OCCUPIED).any()
    r_far, r_near = _cell(1.9, 0)[0], _cell(1.35, 0)[0]
    assert (local[r_far:r_near + 1, 56:73] == FREE).all()  # floor 1.35-1.9 m ahead
    assert (local[:45] == UNKNOWN).all()  # behind the wall
    # the box: occupied 1.5-1.7 m ahead, 0.4-0.6 m to the left, nothing on the right
    rb, cb = _cell(1.5, 0.5)
    assert (local[rb - 2:rb + 2, cb - 4:cb + 5] == OCCUPIED).any()
    assert not (local[52:, 64:] == OCCUPIED).any()


def test_visible_map_agrees_with_the_amodal_map(wall_view):
    scene, _, depth = wall_view
    mesh = scene.combined_mesh()
    grid = GridSpec(x_min=-5.0, y_max=5.0, resolution=RES, shape=(400, 400))
    maps = compute_topdown(mesh, grid, floor_z=0.0)
    amodal = _amodal(maps, (1.0, 0.0, 0.0))
    visible = visible_local_map(depth, dilate_cells=0)
    # every visible free cell is free in the amodal label; occupied cells lie on obstacles
    assert (amodal[visible == FREE] == FREE).mean() > 0.97
    assert _grow(amodal == OCCUPIED, 2)[visible == OCCUPIED].mean() > 0.97
    # what the camera sees is a subset of the amodal label's known cells
    assert (amodal[visible != UNKNOWN] != UNKNOWN).mean() > 0.97


def test_packed_label_layers_give_the_same_amodal_label():
    """One crop of the packed grid (the env sensor's path) equals the two-layer crops."""
    from pointnav_env.local_maps import amodal_local_map_packed, pack_label_layers
    from pointnav_env.scene_sets import build_bundle

    b = build_bundle("house/3", catalog="none")
    packed = b.fine_label_layers
    assert np.array_equal(packed, pack_label_layers(b.fine_classes, b.fine.view_blocking))
    rng = np.random.default_rng(0)
    free = np.argwhere(b.navmap.navigable)
    for r, c in free[rng.choice(len(free), 25, replace=False)]:
        x, y = b.navmap.grid.cell_to_world(np.array([r, c]))
        pose = (float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        expect = amodal_local_map(b.fine_classes, b.fine.view_blocking, b.fine.grid, pose)
        assert np.array_equal(amodal_local_map_packed(packed, b.fine.grid, pose), expect)
    with pytest.raises(ValueError, match="share one grid"):
        pack_label_layers(b.fine_classes, b.fine.view_blocking[:-1])
