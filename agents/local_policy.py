"""Local policies: pose + local goal -> action.

The noise-free one is OccAnt's heuristic (OccAnt, ECCV 2020): forward when the heading
error to the local goal is within 0.9 x the turn angle, else turn toward it."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from pointnav_env import se2
from pointnav_env.actions import Action
from pointnav_env.conventions import TURN_ANGLE_DEG, GridSpec

MOVE_FORWARD, TURN_LEFT, TURN_RIGHT = Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT


def heading_error(pose: np.ndarray, target_xy: np.ndarray) -> float:
    """Signed angle (rad, CCW positive) from the heading of ``pose`` (x, y, yaw) to
    ``target_xy``; both in the same frame."""
    return float(se2.polar_in_frame(pose, target_xy)[1])


@dataclass(frozen=True)
class PolicyContext:
    """What the navigator tells a local policy beside the pose and the local goal:
    ``last_action`` (the action taken on the previous step, an :class:`Action`), and
    ``blocked_window(xy, half)`` -> (blocked bool (2 half + 1, 2 half + 1), its GridSpec):
    the non-navigable cells (obstacles and collision marks dilated by the body radius) of
    the navigator's map in a window centred on the cell of ``xy`` (start frame, m)."""

    last_action: int
    blocked_window: Callable[[np.ndarray, int], tuple[np.ndarray, GridSpec]]


class LocalPolicy(Protocol):
    def act(self, pose: np.ndarray, local_goal: np.ndarray, context: PolicyContext) -> int:
        """MOVE_FORWARD, TURN_LEFT or TURN_RIGHT toward ``local_goal`` (start frame, m)."""
        ...


class HeuristicLocalPolicy:
    """Forward if |heading error| <= ``tolerance`` x the turn angle, else turn toward the
    local goal."""

    def __init__(self, turn_angle_deg: float = TURN_ANGLE_DEG, tolerance: float = 0.9) -> None:
        self.max_error = tolerance * math.radians(turn_angle_deg)

    def act(self, pose: np.ndarray, local_goal: np.ndarray, context: PolicyContext) -> int:
        err = heading_error(pose, local_goal)
        if abs(err) <= self.max_error:
            return MOVE_FORWARD
        return TURN_LEFT if err > 0 else TURN_RIGHT
