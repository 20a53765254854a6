"""The navigator's planning rules on hand-built global maps: clearance with its fallback,
the last-resort clearance, line-of-sight local goals, blocked goals and recovery goals."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from agents.global_map import GlobalMapConfig, global_grid
from agents.planning import PlanConfig, Planner

GRID = global_grid(GlobalMapConfig())
N = GRID.shape[0]


def state(explored: bool = True) -> SimpleNamespace:
    """An empty navigator state: all explored and free (or all unknown)."""
    g = np.zeros((2, N, N), np.float32)
    g[1] = 1.0 if explored else 0.0
    return SimpleNamespace(global_map=g, visited=np.zeros((N, N), bool),
                           collisions=np.zeros((N, N), bool))


def wall(st, x0: float, y0: float, x1: float, y1: float) -> None:
    """Mark the cells of the world rectangle [x0, x1] x [y0, y1] occupied."""
    (ra, ca), (rb, cb) = GRID.world_to_cell(np.array([[x0, y1], [x1, y0]]))
    st.global_map[0, ra:rb + 1, ca:cb + 1] = 1.0


def length_m(path: np.ndarray) -> float:
    return float(np.hypot(*np.diff(path, axis=0).T).sum()) * GRID.resolution


def wall_with_gap(gap: float) -> SimpleNamespace:
    """A wall along x = 1 from y = -3 to 3 with a gap of ``gap`` m centred on y = 0, and a
    free way round it 3.05 m away."""
    st = state()
    wall(st, 1.0, -3.0, 1.05, -gap / 2)
    wall(st, 1.0, gap / 2, 1.05, 3.0)
    return st


def min_clearance(path: np.ndarray, st) -> float:
    """Smallest distance (m) from a path cell centre to an obstacle cell centre."""
    occ = np.argwhere(st.global_map[0] > 0.6)
    d = np.hypot(*(path[:, None, :] - occ[None, :, :]).transpose(2, 0, 1))
    return float(d.min()) * GRID.resolution


def test_wide_clearance_where_the_gap_allows_it() -> None:
    st = wall_with_gap(0.6)  # 12 cells: open with dilation 3
    path = Planner(GRID).plan(st, np.array([0.0, 0.0]), np.array([2.0, 0.0]))
    assert path is not None and length_m(path) == pytest.approx(2.0, abs=0.06)
    assert min_clearance(path, st) > 3 * 0.05  # dilation 3: > 3 cells from every obstacle


def test_narrow_gap_falls_back_to_the_thinner_margin() -> None:
    """A 0.3 m gap (cells 6 wide minus the wall cells) is closed by dilation 3 and open with
    2; the way round is > 1 m longer, so the plan goes through the gap."""
    st = wall_with_gap(0.3)
    planner = Planner(GRID)
    assert planner.plan(state(), np.array([0.0, 0.0]), np.array([2.0, 0.0])) is not None
    path = planner.plan(st, np.array([0.0, 0.0]), np.array([2.0, 0.0]))
    assert path is not None and length_m(path) < 2.5
    wide_only = Planner(GRID, PlanConfig(fallback_dilate_cells=3, last_resort_dilate_cells=3))
    detour = wide_only.plan(st, np.array([0.0, 0.0]), np.array([2.0, 0.0]))
    assert detour is not None and length_m(detour) > 6.0  # round the wall's end


def test_short_detour_keeps_the_wide_margin() -> None:
    """A 0.3 m gap straight ahead (closed by dilation 3) and a 0.6 m gap 0.6 m to the side:
    the way through the wide one is < 1 m longer, so the plan keeps the full clearance."""
    st = state()
    wall(st, 1.0, 0.15, 1.05, 3.0)
    wall(st, 1.0, -0.3, 1.05, -0.15)      # narrow gap y in (-0.15, 0.15)
    wall(st, 1.0, -3.0, 1.05, -0.9)       # wide gap y in (-0.9, -0.3)
    path = Planner(GRID).plan(st, np.array([0.0, 0.0]), np.array([2.0, 0.0]))
    assert path is not None and 2.2 < length_m(path) < 3.0
    assert min_clearance(path, st) > 3 * 0.05  # outside every obstacle's 3-cell disk


def test_pocket_is_left_with_the_last_resort_margin() -> None:
    """The agent stands in a dead-end pocket 0.25 m wide (closed by dilations 3 and 2):
    only the last resort (1 cell) finds the way out."""
    st = state()
    wall(st, -1.0, 0.125, 0.5, 0.175)     # pocket walls at y = +-0.15, open toward -x
    wall(st, -1.0, -0.175, 0.5, -0.125)
    wall(st, 0.5, -0.175, 0.55, 0.175)    # closed end at x = 0.5
    planner = Planner(GRID)
    path = planner.plan(st, np.array([0.2, 0.0]), np.array([-2.0, 0.0]))
    assert path is not None
    no_last = Planner(GRID, PlanConfig(last_resort_dilate_cells=2))
    assert no_last.plan(st, np.array([0.2, 0.0]), np.array([-2.0, 0.0])) is None


def test_local_goal_is_the_farthest_point_in_sight() -> None:
    """An L-shaped route round a wall corner: the local goal stops at the corner (the
    straight line beyond it would cross the wall's margin); without line of sight it is the
    first point 0.25 m along the path."""
    st = state()
    wall(st, 0.5, -3.0, 3.0, 0.3)  # a block ahead-right; the way to (2, 1) turns at x ~ 0.3
    planner = Planner(GRID)
    here, goal = np.array([0.0, 1.0]), np.array([2.0, 1.0])
    path = planner.plan(st, here, goal)
    lg = planner.local_goal(path, here, 0.25, goal)
    assert np.hypot(*(lg - here)) == pytest.approx(1.0, abs=0.08)  # the 1 m cap, straight
    here2, goal2 = np.array([0.0, 0.0]), np.array([2.0, 1.0])
    path2 = planner.plan(st, here2, goal2)
    lg2 = planner.local_goal(path2, here2, 0.25, goal2)
    trav, off = planner.last_traversable
    assert 0.25 <= np.hypot(*(lg2 - here2)) <= 1.0 + 1e-9
    # every cell of the segment to the local goal is traversable on the plan's map
    a, b = planner.cell(here2) - off, planner.cell(lg2) - off
    t = np.linspace(0, 1, 200)[:, None]
    rc = np.rint(a + t * (b - a)).astype(int)
    rc = rc[np.abs(rc - a).max(axis=1) > 1]
    assert trav[rc[:, 0], rc[:, 1]].all()
    plain = Planner(GRID, PlanConfig(local_goal_max=0.0))
    plain.plan(st, here2, goal2)
    lg3 = plain.local_goal(path2, here2, 0.25, goal2)
    assert np.hypot(*(lg3 - here2)) == pytest.approx(0.25, abs=0.036)


def test_blocked_goal_and_recovery_goals() -> None:
    st = state()
    planner = Planner(GRID)
    assert not planner.is_blocked(st, np.array([1.0, 0.0]))
    wall(st, 1.1, -0.5, 1.15, 0.5)
    assert planner.is_blocked(st, np.array([1.0, 0.0]))        # within 2 cells of the wall
    assert not planner.is_blocked(st, np.array([0.8, 0.0]))
    st.visited[planner.cell(np.array([1.0, 0.0]))[0], planner.cell(np.array([1.0, 0.0]))[1]] = True
    assert not planner.is_blocked(st, np.array([1.0, 0.0]))    # visited: the agent stood there
    rng = np.random.default_rng(0)
    for _ in range(10):
        lg, path = planner.recovery_goal(st, np.array([0.0, 0.0]), np.array([5.0, 0.0]), rng)
        d = np.hypot(*lg)
        assert 0.2 <= d <= 0.5 and lg[0] > 0.25              # near, and toward the goal
        back, _ = planner.recovery_goal(st, np.array([0.0, 0.0]), np.array([5.0, 0.0]), rng,
                                        away_from=0.0)
        assert back[0] < 0                                     # behind the +x heading
