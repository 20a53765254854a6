"""The PointNav actions, defined once (Habitat's order), and the previous-action encoding
that every learned policy sees, so that training and serving cannot disagree.

``Action.STOP`` ends an episode; the three moves are forward 0.25 m and turns of 10 deg
(``pointnav_env.conventions``). ``MOVES`` is the order of the waypoint env's discrete action
space (its action ``k`` is ``MOVES[k]``).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Action(IntEnum):
    STOP = 0
    MOVE_FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3


MOVES: tuple[Action, ...] = (Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)
ACTION_NAMES: tuple[str, ...] = tuple(a.name for a in Action)
PREVIOUS_ACTION_SIZE = len(MOVES) + 1


def previous_action_one_hot(action: int | None) -> np.ndarray:
    """(4,) float32 one-hot of the previous move: index ``MOVES.index(action)``, and the last
    entry for "no move yet" (``None``, or STOP)."""
    out = np.zeros(PREVIOUS_ACTION_SIZE, np.float32)
    out[MOVES.index(action) if action in MOVES else len(MOVES)] = 1.0
    return out


def nominal_motion(action: int, forward_step: float, turn_rad: float) -> tuple[float, float]:
    """(forward m, yaw change rad CCW) that PointNav ``action`` commands, before any noise:
    MOVE_FORWARD (``forward_step``, 0), TURN_LEFT (0, +``turn_rad``), TURN_RIGHT
    (0, -``turn_rad``), STOP (0, 0)."""
    forward = forward_step if action == Action.MOVE_FORWARD else 0.0
    dyaw = {Action.TURN_LEFT: turn_rad, Action.TURN_RIGHT: -turn_rad}.get(action, 0.0)
    return forward, dyaw
