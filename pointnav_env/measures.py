"""Measures: small classes with ``reset``, ``update`` and ``value``, reported in ``info``.

Definitions (Habitat's PointNav):
    success   STOP called while the geodesic distance to the goal is < success distance
    SPL       S * L / max(L, P): L the geodesic start-goal distance at reset, P the sum of
              the Euclidean lengths of the steps actually taken
    SoftSPL   the same with S replaced by max(0, 1 - d_T / d_0)
    time      steps so far, STOP included
Dependencies between measures are constructor arguments; the env updates them in order.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from pointnav_env.actions import Action
from pointnav_env.conventions import SUCCESS_DISTANCE

if TYPE_CHECKING:
    from pointnav_env.episodes import PointNavEpisode
    from pointnav_env.simulator import MoveResult, Simulator

STOP = Action.STOP


class Measure:
    """Base class. ``uuid`` is the ``info`` key."""

    uuid: str = ""

    def reset(self, sim: Simulator, episode: PointNavEpisode) -> None:
        raise NotImplementedError

    def update(self, sim: Simulator, episode: PointNavEpisode, action: int,
               move: MoveResult) -> None:
        raise NotImplementedError

    @property
    def value(self) -> Any:
        raise NotImplementedError


class DistanceToGoal(Measure):
    """Geodesic distance (m) from the agent to the goal."""

    uuid = "distance_to_goal"

    def __init__(self) -> None:
        self._d = math.inf

    def reset(self, sim, episode):
        self._d = sim.geodesic_to(episode.goal_position[:2])

    def update(self, sim, episode, action, move):
        self._d = sim.geodesic_to(episode.goal_position[:2])

    @property
    def value(self) -> float:
        return self._d


class PathLength(Measure):
    """Sum of the Euclidean lengths of the steps actually taken (m)."""

    uuid = "path_length"

    def __init__(self) -> None:
        self._p = 0.0

    def reset(self, sim, episode):
        self._p = 0.0

    def update(self, sim, episode, action, move):
        self._p += move.moved

    @property
    def value(self) -> float:
        return self._p


class Success(Measure):
    uuid = "success"

    def __init__(self, distance: DistanceToGoal, success_distance: float = SUCCESS_DISTANCE):
        self.distance, self.success_distance, self._s = distance, success_distance, 0.0

    def reset(self, sim, episode):
        self._s = 0.0

    def update(self, sim, episode, action, move):
        if action == STOP and self.distance.value < self.success_distance:
            self._s = 1.0

    @property
    def value(self) -> float:
        return self._s


def spl(success: float, shortest: float, path: float) -> float:
    """S * L / max(L, P)."""
    return success * shortest / max(shortest, path) if shortest > 0 else 0.0


class SPL(Measure):
    uuid = "spl"

    def __init__(self, success: Success, path: PathLength) -> None:
        self.success, self.path, self._L = success, path, 0.0

    def reset(self, sim, episode):
        self._L = episode.geodesic_distance

    def update(self, sim, episode, action, move):
        pass

    @property
    def value(self) -> float:
        return spl(self.success.value, self._L, self.path.value)


class SoftSPL(Measure):
    uuid = "soft_spl"

    def __init__(self, distance: DistanceToGoal, path: PathLength) -> None:
        self.distance, self.path, self._L, self._d0 = distance, path, 0.0, 0.0

    def reset(self, sim, episode):
        self._L = episode.geodesic_distance
        self._d0 = self.distance.value

    def update(self, sim, episode, action, move):
        pass

    @property
    def value(self) -> float:
        soft = max(0.0, 1.0 - self.distance.value / self._d0) if self._d0 > 0 else 0.0
        return spl(soft, self._L, self.path.value)


class Time(Measure):
    """Steps taken so far, STOP included."""

    uuid = "time"

    def __init__(self) -> None:
        self._t = 0

    def reset(self, sim, episode):
        self._t = 0

    def update(self, sim, episode, action, move):
        self._t += 1

    @property
    def value(self) -> int:
        return self._t


class Collisions(Measure):
    uuid = "collisions"

    def __init__(self) -> None:
        self._n = 0

    def reset(self, sim, episode):
        self._n = 0

    def update(self, sim, episode, action, move):
        self._n += int(move.collided)

    @property
    def value(self) -> int:
        return self._n


class Difficulty(Measure):
    uuid = "difficulty"

    def __init__(self) -> None:
        self._d = ""

    def reset(self, sim, episode):
        self._d = episode.difficulty

    def update(self, sim, episode, action, move):
        pass

    @property
    def value(self) -> str:
        return self._d


def default_measures(success_distance: float = SUCCESS_DISTANCE) -> list[Measure]:
    """The PointNav measures in update order (dependencies first)."""
    dist, path = DistanceToGoal(), PathLength()
    success = Success(dist, success_distance)
    return [dist, path, success, SPL(success, path), SoftSPL(dist, path), Time(),
            Collisions(), Difficulty()]
