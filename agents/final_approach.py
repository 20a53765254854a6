"""The last half metre: turn and step so that the agent STOPs as close to the goal as its
actions allow, not merely inside the stop radius.

With 0.25 m forward steps and 10 deg turns, the stop rule alone ("STOP when the goal
estimate is within 0.15 m") ends a median 0.1 m from the goal *estimate*; under odometry
noise the pose error then adds on top of that, and an agent 0.1 m off in its pose fails at
0.2 m. Two forward steps of 0.25 m, each after any number of turns, reach every point within
0.5 m to within the turn quantisation (about 0.02 m), so near the goal the agent can do
better: it searches every plan of at most two (turns, forward) moves, takes the first
action of the plan that ends closest to the goal (a small price per move and per turn breaks
ties toward short plans), and STOPs when no plan gains at least ``min_gain``. The plan is
searched again every step, so turn and step noise are absorbed as they happen.

Plans whose landing points, or the points half way to them, lie on a blocked cell of the
navigator's map are not taken (obstacles and collision marks dilated by the body radius).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from pointnav_env.actions import Action
from pointnav_env.conventions import FORWARD_STEP, TURN_ANGLE_DEG, GridSpec
from pointnav_env.measures import STOP

MOVE_FORWARD, TURN_LEFT, TURN_RIGHT = Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT


@dataclass(frozen=True)
class ApproachConfig:
    """The final approach's rules (``radius`` 0 turns it off). Defaults chosen on ``train``
    houses (README, "The agent")."""

    radius: float = 0.0          # m, the approach starts when the goal estimate is this close
    tolerance: float = 0.05      # m, STOP at once when the goal estimate is this close
    min_gain: float = 0.03       # m, a plan must end at least this much closer to be taken
    move_cost: float = 0.02      # m added per forward step of a plan (tie-break)
    turn_cost: float = 0.002     # m added per turn of a plan (tie-break)
    max_steps: int = 40          # approach actions per episode before the plain stop rule


def _plans(pose: np.ndarray, step: float, turn: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every plan of one or two (turns, forward) moves from ``pose`` (x, y, yaw; m, rad).

    Returns ``turns`` (P, 2) int (signed turn counts before each forward, CCW positive;
    column 1 is 0 with ``moves`` 1), ``moves`` (P,) int (1 or 2) and ``points`` (P, 2, 2) m
    (the first landing point, the second; the second repeats the first for one-move plans).
    """
    n = int(round(math.pi / turn))
    k = np.arange(-n + 1, n + 1)                      # one full circle of headings
    yaw1 = pose[2] + k * turn
    p1 = pose[:2] + step * np.stack([np.cos(yaw1), np.sin(yaw1)], -1)        # (K, 2)
    k1, k2 = np.meshgrid(k, k, indexing="ij")                                # (K, K)
    yaw2 = yaw1[:, None] + k2 * turn
    p2 = p1[:, None] + step * np.stack([np.cos(yaw2), np.sin(yaw2)], -1)     # (K, K, 2)
    one = np.stack([p1, p1], 1)                                              # (K, 2, 2)
    two = np.stack([np.broadcast_to(p1[:, None], p2.shape), p2], 2).reshape(-1, 2, 2)
    turns = np.concatenate([np.stack([k, np.zeros_like(k)], -1),
                            np.stack([k1.ravel(), k2.ravel()], -1)])
    moves = np.concatenate([np.ones(len(k), int), np.full(k1.size, 2)])
    return turns, moves, np.concatenate([one, two])


def _feasible(pose: np.ndarray, points: np.ndarray, blocked: np.ndarray | None, grid: GridSpec | None) -> np.ndarray:
    """(P,) bool: the plans whose landing points and the points half way to them lie on
    cells that are not ``blocked`` (cells outside ``grid`` count as free: unknown)."""
    if blocked is None or grid is None:
        return np.ones(len(points), bool)
    mid1 = 0.5 * (pose[:2] + points[:, 0])
    mid2 = 0.5 * (points[:, 0] + points[:, 1])
    ok = np.ones(len(points), bool)
    for xy in (mid1, points[:, 0], mid2, points[:, 1]):
        rc = grid.world_to_cell(xy)
        inside = grid.contains(rc)
        hit = np.zeros(len(points), bool)
        hit[inside] = blocked[rc[inside, 0], rc[inside, 1]]
        ok &= ~hit
    return ok


def approach_action(pose: np.ndarray, goal_xy: np.ndarray, config: ApproachConfig,
                    blocked_window: Callable[[np.ndarray, int], tuple[np.ndarray, GridSpec]]
                    | None = None, step: float = FORWARD_STEP,
                    turn_deg: float = TURN_ANGLE_DEG, resolution: float = 0.05) -> int | None:
    """The next action of the final approach, from ``pose`` (x, y, yaw; start frame, m, rad)
    toward ``goal_xy`` (2,) m, same frame.

    Returns ``STOP`` when the goal estimate is within ``config.tolerance`` or no feasible plan
    of at most two moves ends ``config.min_gain`` closer; the first action of the best plan
    otherwise (``TURN_LEFT`` / ``TURN_RIGHT`` toward its first heading, or ``MOVE_FORWARD``);
    ``None`` when the goal is farther than ``config.radius`` (the approach does not apply).
    ``blocked_window(xy, half)``: the navigator's blocked cells around ``xy``
    (:meth:`agents.planner.Planner.blocked_around`, cells of ``resolution`` m); ``None``
    ignores the map.
    """
    pose = np.asarray(pose, np.float64)
    goal = np.asarray(goal_xy, np.float64)
    here = float(np.hypot(*(goal - pose[:2])))
    if here >= config.radius:
        return None
    if here < config.tolerance:
        return STOP
    turn = math.radians(turn_deg)
    turns, moves, points = _plans(pose, step, turn)
    blocked, grid = (None, None)
    if blocked_window is not None:
        half = int(math.ceil(2 * step / resolution)) + 2
        blocked, grid = blocked_window(pose[:2], half)
    final = np.hypot(*(goal - points[:, 1]).T)
    cost = final + config.move_cost * moves + config.turn_cost * np.abs(turns).sum(1)
    cost[~_feasible(pose, points, blocked, grid)] = np.inf
    best = int(np.argmin(cost))
    if not np.isfinite(cost[best]) or final[best] > here - config.min_gain:
        return STOP
    first = int(turns[best, 0])
    if first == 0:
        return MOVE_FORWARD
    return TURN_LEFT if first > 0 else TURN_RIGHT
