"""The goal-distance field: the goal lands where the egocentric crops put it, distances equal
scipy's Dijkstra on the same grid graph, the encoding is relative to the agent, and the map
policy's crops carry it as a sixth channel."""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from agents.goal_field import LEVELS_PER_M, encode_field, goal_cell, goal_distances
from agents.map_memory import CHANNELS, MapMemory, observation_space


def test_goal_cell_follows_the_crop_convention():
    row, col = goal_cell(np.array([2.1, 0.0]))  # ahead: up
    assert row == 53 and col in (63, 64)
    row, col = goal_cell(np.array([2.1, math.pi / 2]))  # left: lower columns
    assert col == 53 and row in (63, 64)
    assert goal_cell(np.array([100.0, 0.0]))[0] == 0  # far: on the border
    assert goal_cell(np.array([100.0, -math.pi / 2]))[1] == 127


def _scipy_distances(blocked: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    h, w = blocked.shape
    rows, cols, costs = [], [], []
    for r in range(h):
        for c in range(w):
            for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1),
                           (1, 1)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < h and 0 <= cc < w and not blocked[r, c] and not blocked[rr, cc]:
                    rows.append(r * w + c)
                    cols.append(rr * w + cc)
                    costs.append(math.hypot(dr, dc))
    graph = coo_matrix((costs, (rows, cols)), shape=(h * w, h * w)).tocsr()
    return dijkstra(graph, indices=goal[0] * w + goal[1]).reshape(h, w)


def test_distances_equal_scipys_dijkstra():
    rng = np.random.default_rng(0)
    blocked = rng.random((24, 24)) < 0.25
    blocked[5, 6] = False
    for goal in ((5, 6), (20, 3)):
        ours = goal_distances(blocked, goal)
        free = blocked.copy()
        free[max(goal[0] - 1, 0):goal[0] + 2, max(goal[1] - 1, 0):goal[1] + 2] = False
        expected = _scipy_distances(free, goal)
        assert np.array_equal(np.isinf(ours), np.isinf(expected))
        finite = np.isfinite(expected)
        assert np.allclose(ours[finite], expected[finite], atol=1e-4)


def test_encoding_is_relative_to_the_agent():
    dist = np.full((9, 9), np.inf, np.float32)
    dist[4, 4], dist[4, 5], dist[0, 0] = 10.0, 5.0, 200.0  # cells of 0.2 m
    out = encode_field(dist)
    assert out[4, 4] == 128 and out[4, 5] == round(128 + LEVELS_PER_M * 1.0)
    assert out[0, 0] == 1 and out[8, 8] == 0  # clipped far, zero unreachable


def test_memory_crops_carry_the_field_as_a_sixth_channel():
    memory = MapMemory(goal_field=True)
    channels = np.zeros((2, 128, 128), np.float32)  # an empty local map: nothing known
    memory.update(channels, np.zeros(3), None)
    obs = memory.observation(np.array([2.0, 0.0]))  # the goal 2 m ahead
    space = observation_space(goal_field=True)
    assert space.contains(obs) and obs["map_fine"].shape[0] == len(CHANNELS) + 1
    fine = obs["map_fine"][-1].astype(int)
    assert fine[2, 32] > fine[32, 32] > fine[61, 32]  # brighter toward the goal
    assert abs(fine[32, 32] - 128) <= 4
