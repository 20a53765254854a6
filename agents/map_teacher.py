"""The A* navigator as a teacher for map policies (issue 35): it shadows a trajectory in
``IndoMapNav-v0`` that another policy drives, and labels each step with the motion it would
have taken.

The teacher is :class:`agents.navigator.Navigator` with the oracle mapper reading the env's
``sensors`` (the local map exactly as the env registered it, corruption included), so it plans
on the same map the student sees, with the same pose; only its internal state (plan, local
goal, collision width, escape queue) is its own. After each step the action that was really
executed is written back as its last action, so its collision rule reads the student's
moves. STOP labels are dropped: the map policies leave STOP to the rule
(:func:`agents.e2e.rule_action`).
"""

from __future__ import annotations

import numpy as np

from agents.e2e import MOTIONS
from agents.mappers import OracleMapper
from agents.navigator import Navigator, NavigatorConfig

#: PointNav action -> the map policy's motion index (0 forward, 1 left, 2 right)
MOTION_INDEX = {action: index for index, action in enumerate(MOTIONS)}


class NavigatorTeacher:
    """``reset(seed)`` per episode, ``label(sensors)`` before each step, ``executed(action)``
    after it."""

    def __init__(self, config: NavigatorConfig | None = None, seed: int = 0) -> None:
        self.navigator = Navigator(OracleMapper(), config, seed=seed)

    def reset(self, seed: int | None = None) -> None:
        self.navigator.reset(seed)

    def label(self, sensors: dict[str, np.ndarray]) -> int | None:
        """The motion index the navigator picks on ``sensors`` (``IndoMapNav-v0.sensors``),
        or None where it would STOP."""
        return MOTION_INDEX.get(self.navigator.act(sensors))

    def executed(self, action: int) -> None:
        """The PointNav ``action`` the env really took this step."""
        self.navigator.state.last_action = int(action)
