"""Shortest-path follower (like Habitat's greedy geodesic follower): the action that follows
the geodesic to the goal, and STOP once within the success distance. It proves that
episodes are solvable and is the upper bound of every PointNav table.

At each step it looks ahead over every heading reachable by turning (k x the turn angle,
k = -n..n) followed by one forward step, simulated with the env's collision rule, and takes
the first action toward the heading whose step ends geodesically closest to the goal
(among headings within ``tolerance`` metres of the best, the one closest to the direction
of the next vertex of the shortest path, so that the heading stays steady). Unlike steering at the
next path vertex, this never pushes into a
wall that the quantised headings cannot clear.
"""

from __future__ import annotations

import math

import numpy as np

from pointnav_env.env import MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, IndoPointNavEnv
from pointnav_env.measures import STOP
from pointnav_env.navmap import UnreachableError

MIN_PROGRESS = 0.01  # m of geodesic a chosen forward step must gain


class ShortestPathFollower:
    """Acts on an :class:`IndoPointNavEnv` using its ground truth (scene, pose, goal).

    ``stop_distance`` defaults to 0.75 x the env's success distance, a margin for the
    geodesic's discretisation."""

    def __init__(self, env, stop_distance: float | None = None, tolerance: float = 0.02
                 ) -> None:
        self.env: IndoPointNavEnv = env.unwrapped
        self.tolerance = float(tolerance)
        self.stop_distance = (0.75 * self.env.success_distance if stop_distance is None
                              else float(stop_distance))

    def act(self) -> int:
        """The next action for the env's current state."""
        env, sim = self.env, self.env.sim
        nav = sim.bundle.navmap
        goal = np.asarray(env.episode.goal_position[:2], float)
        field = nav.distance_field(goal)
        a = sim.agent
        here = nav._sample(field, a.xy)
        if here < self.stop_distance:
            return STOP
        turn = math.radians(env.config.turn_angle_deg)
        n = int(math.ceil(math.pi / turn))
        ks = list(range(-n, n + 1))
        ends = {k: nav._sample(field, sim.forward_result(a.x, a.y, a.yaw + k * turn)[:2])
                for k in ks}
        best = min(ends.values())
        best_k = None
        if best <= here - MIN_PROGRESS:
            # among headings whose step is near-best, the one closest to the direction of
            # the next path vertex (then the fewest turns): steady headings, no zigzag
            aim = self._aim(nav, a, goal)
            good = [k for k in ks if ends[k] <= best + self.tolerance]

            def err(k: int) -> float:
                return abs(math.remainder(a.yaw + k * turn - aim, 2 * math.pi))

            # keep going straight while within one turn step of the aim (hysteresis)
            best_k = (
                0 if 0 in good and err(0) <= turn else min(good, key=lambda k: (err(k), abs(k)))
            )
        if best_k is None:  # no heading makes progress: turn toward the goal and retry
            heading = math.atan2(goal[1] - a.y, goal[0] - a.x)
            return TURN_LEFT if math.sin(heading - a.yaw) >= 0 else TURN_RIGHT
        if best_k == 0:
            return MOVE_FORWARD
        return TURN_LEFT if best_k > 0 else TURN_RIGHT

    @staticmethod
    def _aim(nav, a, goal: np.ndarray) -> float:
        """Heading (rad) from the agent to the next vertex of the shortest path."""
        try:
            path = nav.shortest_path(a.xy, goal)
        except UnreachableError:
            path = np.array([a.xy, goal])
        target = next((p for p in path[1:] if np.linalg.norm(p - a.xy) > 0.05), goal)
        return math.atan2(target[1] - a.y, target[0] - a.x)


def wandering_action(
    follower: ShortestPathFollower, rng: np.random.Generator, random_prob: float
) -> int:
    """The follower's next action, replaced by a random move (forward, left or right) in
    ``random_prob`` of the steps and instead of STOP: walks that turn, detour and bump into
    furniture as navigating agents do (the pose benchmark's and the pose network's walks)."""
    action = follower.act()
    if action == STOP or rng.random() < random_prob:
        action = int(rng.integers(MOVE_FORWARD, TURN_RIGHT + 1))
    return action
