"""``IndoMapNav-v0``: render-free PointNav on the agent's own map, for training policies on
maps (OccAnt / Active Neural SLAM put the learning there) at many steps a second.

The task is ``IndoPointNav-v0``'s, played by it: the same houses, episodes, actions (STOP,
forward 0.25 m, turns of 10 deg), motion and collision rule, actuation and odometry noise,
reward, success (0.2 m) and SPL; only nothing is rendered. Instead the env keeps the map an
agent would have built so far, as the navigator keeps it (:class:`agents.navigator.Navigator`
with the oracle mapper): each step the amodal ground-truth local map at the agent's pose (the
``local_map`` sensor) is registered into a global map in the episode-start frame with the pose
sensor's reading (:func:`agents.global_map.register`, the navigator's map config), the
centre's trail is marked (:func:`agents.global_map.mark_trail`), and a forward step that the
pose sensor saw move less than ``collision_ratio`` x the step marks a collision patch ahead
(:func:`agents.collision_marks.collision_patch_cells`, one cell wide).

``map_errors`` (a mapper name, e.g. ``"indolayout"``, or an
:class:`agents.map_errors.ErrorModel`) corrupts each local map before registration with that
mapper's error model (missed and hallucinated cells by range, side and boundary, fitted on
train frames by ``experiments.fit_map_errors``; draws seeded by the frame, so the same view
always gives the same map, as a mapper's does), so that a policy trained here sees maps like
those the mapper will give it.

The observation is :class:`agents.map_memory.MapMemory`'s (``map_fine``, ``map_coarse``:
(5, 64, 64) uint8 egocentric crops at 0.05 and 0.2 m, with ``goal_field=True`` a sixth
channel, the goal-distance field of the map, :mod:`agents.goal_field`; ``goal``;
``prev_action``); ``memory`` holds the map (``global_map``, ``trail`` and ``collisions`` are
its full maps, for tests and pictures); ``sensors`` is the last step's task observation
(``SENSORS``) with the local map as it was registered, corruption included: what a teacher
that shadows the agent sees (:mod:`agents.map_teacher`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from agents.global_map import GlobalMapConfig, classes_to_channels
from agents.map_errors import ErrorModel, shipped_error_model
from agents.map_memory import ACTIONS, CHANNELS, MapMemory, observation_space
from pointnav_env.env import IndoPointNavEnv

SENSORS = ("local_map", "pose", "pointgoal_with_gps_compass")
__all__ = ["CHANNELS", "SENSORS", "IndoMapNavEnv"]


class IndoMapNavEnv(gym.Env):
    """See the module docstring. Keyword arguments other than those below go to
    :class:`~pointnav_env.env.IndoPointNavEnv` (``num_scenes``, ``world``, ``episodes``,
    ``actuation_noise``, ``odometry_noise``, ...); its ``sensors`` are this env's."""

    metadata = {"render_modes": []}

    def __init__(self, split: str = "train", *, map_config: GlobalMapConfig | None = None,
                 collision_ratio: float = 0.7, collision_length: int = 2,
                 agent_radius_mark: float = 0.1, map_errors: str | ErrorModel | None = None,
                 goal_field: bool = False, **pointnav: Any) -> None:
        if "sensors" in pointnav:
            raise ValueError("IndoMapNav-v0 chooses its own sensors; drop sensors=")
        self.map_errors = (shipped_error_model(map_errors) if isinstance(map_errors, str)
                           else map_errors)
        self.task = IndoPointNavEnv(split, sensors=SENSORS, **pointnav)
        self.memory = MapMemory(map_config, forward_step=self.task.config.forward_step,
                                collision_ratio=collision_ratio,
                                collision_length=collision_length,
                                agent_radius_mark=agent_radius_mark,
                                goal_field=goal_field)
        self.map_config = self.memory.map_config
        self.action_space = spaces.Discrete(ACTIONS)
        self.observation_space = observation_space(goal_field)

    # --- gym API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        obs, info = self.task.reset(seed=seed, options=options)
        self.memory.reset()
        return self._update(obs, None), info

    def step(self, action: int | np.integer
             ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.task.step(action)
        return self._update(obs, int(action)), reward, terminated, truncated, info

    @property
    def episode(self):
        return self.task.episode

    @property
    def sim(self):
        """The task's simulator (oracles and evaluation only, as ``IndoPointNav-v0``'s)."""
        return self.task.sim

    def close(self) -> None:
        self.task.close()

    # --- the agent's map ------------------------------------------------------------------
    def _update(self, obs: dict[str, np.ndarray], action: int | None) -> dict[str, np.ndarray]:
        """Register this step's (optionally corrupted) local map; the policy's observation."""
        local = obs["local_map"]
        if self.map_errors is not None:
            local = self.map_errors.corrupt_frame(local)
        self.sensors = {**obs, "local_map": local}  # what was registered (a teacher's view)
        self.memory.update(classes_to_channels(local), obs["pose"], action)
        return self.memory.observation(obs["pointgoal_with_gps_compass"])

    @property
    def global_map(self) -> np.ndarray:
        """(2, size, size) float32 ``[P(occ | exp), P(exp)]`` map so far."""
        return self.memory.global_map

    @property
    def bits(self) -> np.ndarray:
        """(size, size) uint8 bit planes of ``CHANNELS``."""
        return self.memory.bits

    def layers(self, window: tuple[slice, slice] | None = None) -> np.ndarray:
        """(5, H, W) bool ``CHANNELS`` of the whole map, or of a (rows, cols) window."""
        return self.memory.layers(window)

    @property
    def trail(self) -> np.ndarray:
        """(size, size) bool: the cells the agent's centre has crossed."""
        return self.memory.plane("trail")

    @property
    def collisions(self) -> np.ndarray:
        """(size, size) bool: the collision patches marked so far."""
        return self.memory.plane("collisions")
