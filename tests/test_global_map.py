"""Registration geometry (hand geometry and local_map_grid), footprint, aggregation rules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.global_map import (
    GlobalMapConfig,
    explored_mask,
    global_grid,
    mark_trail,
    new_global_map,
    planning_obstacles,
    probs_to_channels,
    register,
)
from pointnav_env.conventions import local_map_grid

CFG = GlobalMapConfig()
GRID = global_grid(CFG)

# A 0.2 m x 0.2 m blob (8 x 8 local cells) centred 1 m straight ahead of the agent:
# local rows 84..91 have forward = (128 - r - 0.5) * 0.025 in [0.9125, 1.0875] (mean 1.0),
# columns 60..67 have left in [-0.0875, 0.0875] (mean 0).
AHEAD = (slice(84, 92), slice(60, 68))
# A second, 0.1 m blob 0.5 m ahead and 0.5 m to the agent's left (columns left of 64).
LEFT = (slice(106, 110), slice(42, 46))  # forward (128 - 108) * 0.025, left (64 - 44) * 0.025


def local_map(blobs=(AHEAD,), explored: float = 1.0, occ: float = 1.0) -> np.ndarray:
    loc = np.zeros((2, 128, 128), dtype=np.float32)
    loc[1] = explored
    for rows, cols in blobs:
        loc[0, rows, cols] = occ
    return loc


def cell_of(x: float, y: float) -> tuple[int, int]:
    r, c = GRID.world_to_cell(np.array([x, y]))
    return int(r), int(c)


def occupancy_centroid(global_map: np.ndarray, window: tuple[int, int, int, int]) -> np.ndarray:
    """World [x, y] centroid of P(occ | exp) inside a cell window (r0, r1, c0, c1)."""
    r0, r1, c0, c1 = window
    w = global_map[0, r0:r1, c0:c1]
    rr, cc = np.mgrid[r0:r1, c0:c1]
    xy = GRID.cell_to_world(np.stack([rr, cc], axis=-1))
    return (xy * w[..., None]).sum(axis=(0, 1)) / w.sum()


def test_grid_is_centred_on_the_origin() -> None:
    assert GRID.x_min == pytest.approx(-961 * 0.05 / 2) and GRID.y_max == pytest.approx(24.025)
    assert cell_of(0.0, 0.0) == (480, 480)
    assert cell_of(1.0, 0.0) == (480, 500) and cell_of(0.0, 1.0) == (460, 480)


def test_probs_to_channels() -> None:
    probs = np.zeros((3, 128, 128), dtype=np.float32)
    probs[:, 0, 0] = (0.5, 0.3, 0.2)
    probs[:, 0, 1] = (1.0, 0.0, 0.0)
    probs[:, 0, 2] = (0.0, 0.9, 0.1)
    ch = probs_to_channels(probs)
    assert ch.shape == (2, 128, 128) and ch.dtype == np.float32
    np.testing.assert_allclose(ch[:, 0, 0], (0.6, 0.5), atol=1e-6)
    np.testing.assert_allclose(ch[:, 0, 1], (0.0, 0.0), atol=1e-6)
    np.testing.assert_allclose(ch[:, 0, 2], (0.9, 1.0), atol=1e-6)
    with pytest.raises(ValueError, match="unknown, occupied, free"):
        probs_to_channels(np.zeros((2, 128, 128)))


# Hand geometry: 1 m ahead and 0.5 m ahead + 0.5 m left of each pose, in the start frame.
POSES = [
    ((0.0, 0.0, 0.0), (1.0, 0.0), (0.5, 0.5)),
    ((1.0, 0.0, math.pi / 2), (1.0, 1.0), (0.5, 0.5)),
    ((0.0, 0.0, math.pi), (-1.0, 0.0), (-0.5, -0.5)),
    ((0.0, 0.0, -math.pi / 2), (0.0, -1.0), (0.5, -0.5)),
]


@pytest.mark.parametrize("pose,ahead,left", POSES)
def test_blobs_land_where_hand_geometry_says(pose, ahead, left) -> None:
    out = register(new_global_map(CFG), local_map((AHEAD, LEFT)), pose, CFG)
    for (x, y), half in ((ahead, 3), (left, 2)):
        r, c = cell_of(x + 1e-9, y + 1e-9)
        np.testing.assert_allclose(occupancy_centroid(out, (r - half, r + half + 1,
                                                            c - half, c + half + 1)),
                                   (x, y), atol=1e-3)
    # The 0.2 m blob's edges lie on global cell centres: its outermost local cells fall in
    # the edge cells, which keep full occupancy (max), so a 5 x 5 square is occupied and
    # nothing beyond it
    r, c = cell_of(ahead[0] + 1e-9, ahead[1] + 1e-9)
    expected = np.zeros((7, 7))
    expected[1:6, 1:6] = 1.0
    np.testing.assert_allclose(out[0, r - 3:r + 4, c - 3:c + 4], expected, atol=1e-6)
    obstacles = planning_obstacles(out, CFG)
    assert obstacles[r - 2:r + 3, c - 2:c + 3].all()
    assert 4 <= obstacles.sum() - 25 <= 9  # the 0.1 m blob: 2 x 2 cells, up to 3 x 3 rotated


def test_one_cell_legs_survive_registration() -> None:
    """A local map of isolated 0.025 m obstacles (table legs) on free floor: at any pose each
    leg makes its global cell a planning obstacle, and nothing else is one."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        pose = (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)),
                float(rng.uniform(-np.pi, np.pi)))
        loc = np.zeros((2, 128, 128), np.float32)
        loc[1] = 1.0
        legs = np.stack([rng.integers(10, 118, 12), rng.integers(10, 118, 12)], -1)
        loc[0, legs[:, 0], legs[:, 1]] = 1.0
        out = register(new_global_map(CFG), loc, pose, CFG)
        obstacles = planning_obstacles(out, CFG)
        leg_cells = GRID.world_to_cell(local_map_grid(pose)[legs[:, 0], legs[:, 1]])
        expected = np.zeros_like(obstacles)
        expected[leg_cells[:, 0], leg_cells[:, 1]] = True
        np.testing.assert_array_equal(obstacles, expected)


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, math.pi, -math.pi / 2])
def test_aligned_pose_transfers_blob_cells_exactly(yaw: float) -> None:
    """Offset by half a global cell the local cells tile the global ones, so the blob's
    global cells are exactly those that contain its local cell centres (local_map_grid)."""
    pose = (0.3 + 0.025, -0.2 + 0.025, yaw)
    out = register(new_global_map(CFG), local_map(), pose, CFG)
    centres = local_map_grid(pose)[AHEAD].reshape(-1, 2)
    expected = np.zeros((961, 961), dtype=bool)
    cells = GRID.world_to_cell(centres)
    expected[cells[:, 0], cells[:, 1]] = True
    assert expected.sum() == 16
    np.testing.assert_array_equal(out[0] > 0.5, expected)
    np.testing.assert_allclose(out[0][expected], 1.0, atol=1e-3)


def agent_frame(pose) -> tuple[np.ndarray, np.ndarray]:
    """(forward, left) in metres of every global cell centre, relative to ``pose``."""
    rr, cc = np.mgrid[:961, :961]
    xy = GRID.cell_to_world(np.stack([rr, cc], axis=-1))
    x, y, yaw = pose
    dx, dy = xy[..., 0] - x, xy[..., 1] - y
    return math.cos(yaw) * dx + math.sin(yaw) * dy, -math.sin(yaw) * dx + math.cos(yaw) * dy


@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (1.3, -2.1, 0.7), (-5.0, 3.0, -2.4)])
def test_footprint_only_is_touched(pose) -> None:
    before = np.full((2, 961, 961), 0.3, dtype=np.float32)
    out = register(before, local_map(explored=0.9, occ=0.0), pose, CFG)
    forward, left = agent_frame(pose)
    margin = 0.05  # one global cell
    inside = (forward > margin) & (forward < 3.2 - margin) & (np.abs(left) < 1.6 - margin)
    outside = (forward < -margin) | (forward > 3.2 + margin) | (np.abs(left) > 1.6 + margin)
    changed = (out != before).any(axis=0)
    assert changed[inside].all()
    assert not changed[outside].any()
    np.testing.assert_allclose(out[1][inside], 0.9 * 0.3 + 0.1 * 0.9, atol=1e-5)
    np.testing.assert_allclose(out[0][inside], 0.9 * 0.3, atol=1e-5)
    assert np.shares_memory(out, before) is False and (before == 0.3).all()


def test_moving_average_first_copy_then_blend() -> None:
    g = register(new_global_map(CFG), local_map(explored=0.8, occ=0.7), (0.0, 0.0, 0.0), CFG)
    r, c = cell_of(1.0, 0.0)
    np.testing.assert_allclose(g[:, r, c], (0.7, 0.8), atol=1e-5)  # empty cell: copied
    g = register(g, local_map(explored=1.0, occ=0.0), (0.0, 0.0, 0.0), CFG)
    np.testing.assert_allclose(g[:, r, c], (0.9 * 0.7, 0.9 * 0.8 + 0.1), atol=1e-5)
    g = register(g, local_map(explored=1.0, occ=1.0), (0.0, 0.0, 0.0), CFG)
    np.testing.assert_allclose(g[:, r, c], (0.9 * 0.63 + 0.1, 0.9 * 0.82 + 0.1), atol=1e-5)


def test_threshold_keeps_low_confidence_cells() -> None:
    g = register(new_global_map(CFG), local_map(explored=0.59, occ=1.0), (0.0, 0.0, 0.0), CFG)
    assert not g.any()  # P(explored) below the threshold: nothing is written
    g = register(new_global_map(CFG), local_map(explored=0.61, occ=1.0), (0.0, 0.0, 0.0), CFG)
    r, c = cell_of(1.0, 0.0)
    np.testing.assert_allclose(g[:, r, c], (1.0, 0.61), atol=1e-5)
    assert planning_obstacles(g, CFG)[r, c] and not planning_obstacles(g, CFG, 0.7)[r, c]
    h = g.copy()
    h[:, r, c] = (0.6, 0.9)  # P(occ | exp) at (not above) the threshold
    assert not planning_obstacles(h, CFG)[r, c] and planning_obstacles(h, CFG, 0.5)[r, c]
    assert explored_mask(g)[r, c] and not explored_mask(g, threshold=0.7)[r, c]
    kept = register(g, local_map(explored=0.5, occ=0.0), (0.0, 0.0, 0.0), CFG)
    np.testing.assert_array_equal(kept, g)


def test_max_aggregation() -> None:
    cfg = GlobalMapConfig(aggregation="max")
    r, c = cell_of(1.0, 0.0)
    g = new_global_map(cfg)
    g[:, r, c] = (0.4, 0.9)
    g = register(g, local_map(explored=0.5, occ=0.7), (0.0, 0.0, 0.0), cfg)
    np.testing.assert_allclose(g[:, r, c], (0.7, 0.9), atol=1e-5)
    np.testing.assert_allclose(g[:, r, c + 1], (0.7, 0.5), atol=1e-5)  # no threshold in "max"
    r2, c2 = cell_of(2.0, 0.5)
    np.testing.assert_allclose(g[:, r2, c2], (0.0, 0.5), atol=1e-5)
    g = register(g, local_map(explored=0.2, occ=0.1), (0.0, 0.0, 0.0), cfg)
    np.testing.assert_allclose(g[:, r, c], (0.7, 0.9), atol=1e-5)


def test_unexplored_neighbours_do_not_dilute_occupancy() -> None:
    """P(occ | exp) is interpolated as P(occ) / P(exp): an explored obstacle next to unknown
    cells keeps P(occ | exp) = 1 where the warp blends it with the unknown (seen through
    "max", which has no threshold)."""
    cfg = GlobalMapConfig(aggregation="max")
    loc = np.zeros((2, 128, 128), dtype=np.float32)
    loc[:, AHEAD[0], AHEAD[1]] = 1.0
    g = register(new_global_map(cfg), loc, (0.0, 0.0, 0.0), cfg)
    r, c = cell_of(1.1, 0.0)  # on the blob's edge: half explored
    np.testing.assert_allclose(g[:, r, c], (1.0, 0.5), atol=2e-3)
    np.testing.assert_allclose(g[:, r, c + 1], (0.0, 0.0), atol=1e-6)


def test_inplace_and_bad_input() -> None:
    g = new_global_map(CFG)
    out = register(g, local_map(), (0.0, 0.0, 0.0), CFG, inplace=True)
    assert out is g and g.any()
    far = register(new_global_map(CFG), local_map(), (100.0, 0.0, 0.0), CFG)
    assert not far.any()  # entirely off the map: nothing to do
    with pytest.raises(ValueError, match="local_channels"):
        register(g, np.zeros((3, 128, 128)), (0.0, 0.0, 0.0), CFG)
    with pytest.raises(ValueError, match="new_global_map"):
        register(g.astype(np.float64), local_map(), (0.0, 0.0, 0.0), CFG)


def test_mark_trail_lines_single_cells_and_bits() -> None:
    cfg = GlobalMapConfig(size=21)  # 0.05 m cells, origin at cell (10, 10)
    grid = global_grid(cfg)
    seen = np.zeros((21, 21), bool)
    mark_trail(seen, grid, np.array([0.0, 0.0]), np.array([0.25, 0.0]))  # 5 cells east
    assert seen.sum() == 6 and seen[10, 10:16].all()
    mark_trail(seen, grid, np.array([0.25, 0.0]), np.array([0.26, 0.01]))  # a turn, one cell
    assert seen.sum() == 6
    bits = np.full((21, 21), 0b100, np.uint8)
    mark_trail(bits, grid, np.array([0.0, 0.0]), np.array([0.0, 0.0]), value=0b1)
    mark_trail(bits, grid, np.array([0.0, 0.1]), np.array([0.0, -0.1]), value=0b10)
    assert bits[10, 10] == 0b111 and bits[8, 10] == bits[12, 10] == 0b110
    assert np.count_nonzero(bits != 0b100) == 5
    mark_trail(seen, grid, np.array([5.0, 5.0]), np.array([5.0, 5.0]))  # off the grid: no-op
    assert seen.sum() == 6
