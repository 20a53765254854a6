"""The navigator's planning rules on hand-built global maps: clearance from the costmap
(open gaps centred, narrow ones kept open, cheap detours for clearance), line-of-sight local
goals, blocked goals and recovery goals."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from agents.global_map import GlobalMapConfig, global_grid
from agents.planner import PlanConfig, Planner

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


def crossing_y(path: np.ndarray, x: float) -> float:
    """World y where a path crosses the column of world x."""
    c = GRID.world_to_cell(np.array([x, 0.0]))[1]
    return float(GRID.cell_to_world(path[path[:, 1] == c])[:, 1].mean())


def test_open_gap_is_crossed_in_its_middle() -> None:
    st = wall_with_gap(0.6)
    path = Planner(GRID).plan(st, np.array([0.0, 0.0]), np.array([2.0, 0.0]))
    assert path is not None and length_m(path) == pytest.approx(2.0, abs=0.06)
    assert abs(crossing_y(path, 1.025)) <= 0.05
    assert min_clearance(path, st) >= 0.25


def test_narrow_gap_stays_open_and_is_centred() -> None:
    """A 0.3 m gap: what a 0.1 m body dilation of the 5 cm map would close; the path goes
    through its centre line instead of round the 3 m wall."""
    st = wall_with_gap(0.3)
    path = Planner(GRID).plan(st, np.array([0.0, 0.0]), np.array([2.0, 0.0]))
    assert path is not None and length_m(path) < 2.2
    assert abs(crossing_y(path, 1.025)) <= 0.026
    assert min_clearance(path, st) >= 0.1


def test_cheap_detour_buys_clearance() -> None:
    """A 0.3 m gap straight ahead and a 0.6 m gap 0.6 m to the side (0.33 m longer): a high
    clearance weight takes the wide gap, no weight the straight line."""
    st = state()
    wall(st, 1.0, 0.15, 1.05, 3.0)
    wall(st, 1.0, -0.3, 1.05, -0.15)      # narrow gap y in (-0.15, 0.15)
    wall(st, 1.0, -3.0, 1.05, -0.9)       # wide gap y in (-0.9, -0.3)
    path = Planner(GRID, PlanConfig(clearance_weight=20.0)).plan(
        st, np.array([0.0, 0.0]), np.array([2.0, 0.0]))
    assert path is not None and 2.2 < length_m(path) < 3.0
    assert -0.8 < crossing_y(path, 1.025) < -0.4
    strict = Planner(GRID, PlanConfig(clearance_weight=0.0))   # no clearance cost: straight
    assert abs(crossing_y(strict.plan(st, np.array([0.0, 0.0]), np.array([2.0, 0.0])), 1.025)) < 0.1


def test_pocket_is_left_along_its_centre_line() -> None:
    """The agent stands in a dead-end pocket 0.25 m wide: it plans out along the middle."""
    st = state()
    wall(st, -1.0, 0.125, 0.5, 0.175)     # pocket walls at y = +-0.15, open toward -x
    wall(st, -1.0, -0.175, 0.5, -0.125)
    wall(st, 0.5, -0.175, 0.55, 0.175)    # closed end at x = 0.5
    path = Planner(GRID).plan(st, np.array([0.2, 0.0]), np.array([-2.0, 0.0]))
    assert path is not None
    inside = GRID.cell_to_world(path)
    inside = inside[(inside[:, 0] > -1.0) & (inside[:, 0] < 0.2)]
    assert np.abs(inside[:, 1]).max() <= 0.026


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
    assert planner.is_blocked(st, np.array([1.0, 0.0]))        # 2 cells (the body radius)
    assert not planner.is_blocked(st, np.array([0.95, 0.0]))   # 3 cells: costly, not blocked
    here = planner.cell(np.array([1.0, 0.0]))
    st.visited[here[0], here[1]] = True
    assert not planner.is_blocked(st, np.array([1.0, 0.0]))    # visited: the agent stood there
    rng = np.random.default_rng(0)
    for _ in range(10):
        lg, path = planner.recovery_goal(st, np.array([0.0, 0.0]), np.array([5.0, 0.0]), rng)
        d = np.hypot(*lg)
        assert 0.2 <= d <= 0.5 and lg[0] > 0.25              # near, and toward the goal
        back, _ = planner.recovery_goal(st, np.array([0.0, 0.0]), np.array([5.0, 0.0]), rng,
                                        away_from=0.0)
        assert back[0] < 0                                     # behind the +x heading


def test_unknown_space_costs_more_than_mapped_free_space() -> None:
    """Goal 2 m ahead across unmapped space, or 2.6 m round through a mapped corridor: with
    unknown cells costing 2, the plan takes the mapped way; with 1 (OccAnt: unknown is
    free), the straight line."""
    st = state(explored=False)
    here, goal = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    (r0, c0), (r1, c1) = GRID.world_to_cell(np.array([[-0.3, 0.95], [2.3, -0.3]]))
    st.global_map[1, r0:r1 + 1, c0:c1 + 1] = 1.0          # a mapped band ...
    (r2, c2), (r3, c3) = GRID.world_to_cell(np.array([[0.3, 0.35], [1.7, -0.3]]))
    st.global_map[1, r2:r3 + 1, c2:c3 + 1] = 0.0          # ... with an unmapped hole ahead
    mapped = Planner(GRID).plan(st, here, goal)
    ys = GRID.cell_to_world(mapped)[:, 1]
    assert ys.max() > 0.4                                  # round the hole, through mapped cells
    free = Planner(GRID, PlanConfig(unknown_extra_cost=0.0)).plan(st, here, goal)
    assert (np.abs(GRID.cell_to_world(free)[:, 1]).max() < 0.06
            and length_m(free) == pytest.approx(2.0, abs=0.06))
