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

Observation (``Dict``):
    ``map_fine``   (5, 64, 64) uint8 in {0, 255}: egocentric crop at 0.05 m (3.2 m a side),
                   the agent at the centre facing up (row 0 ahead); channels ``CHANNELS``:
                   obstacle, free (explored, not obstacle), explored, collision marks, trail.
    ``map_coarse`` (5, 64, 64) uint8: the same at 0.2 m (12.8 m), each cell the OR of the 4 x 4
                   fine cells it covers (a thin wall survives the coarser scale).
    ``goal``       (3,) float32: distance (m), cos and sin of the bearing (CCW from the
                   heading) of the goal, from ``pointgoal_with_gps_compass``.
    ``prev_action`` (5,) float32: one-hot of the previous action (0-3; last entry: none yet).

``global_map``, ``trail`` and ``collisions`` are the full maps (for tests and pictures);
``bits`` holds the five channels as bit planes of one uint8 grid (the trail and collision
marks only there), updated where each step changed the map, so that a crop is one
``cv2.warpAffine``.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from agents.collision_marks import collision_patch_cells
from agents.global_map import (
    GlobalMapConfig,
    classes_to_channels,
    explored_cells,
    global_grid,
    mark_trail,
    new_global_map,
    obstacle_mask,
    register_into,
)
from agents.map_errors import ErrorModel, shipped_error_model
from agents.map_kernels import refresh_map_bits, unpack_planes
from pointnav_env.env import MOVE_FORWARD, IndoPointNavEnv
from pointnav_env.sensors import MAX_RANGE
from pointnav_env.waypoint_env import egocentric_centre_matrix

CHANNELS = ("obstacle", "free", "explored", "collisions", "trail")
CROP = 64
FINE_RESOLUTION = 0.05
COARSE_FACTOR = 4  # coarse cells are 4 x 4 fine cells: 0.2 m
SENSORS = ("local_map", "pose", "pointgoal_with_gps_compass")
ACTIONS = 4


class IndoMapNavEnv(gym.Env):
    """See the module docstring. Keyword arguments other than those below go to
    :class:`~pointnav_env.env.IndoPointNavEnv` (``num_scenes``, ``world``, ``episodes``,
    ``actuation_noise``, ``odometry_noise``, ...); its ``sensors`` are this env's."""

    metadata = {"render_modes": []}

    def __init__(self, split: str = "train", *, map_config: GlobalMapConfig | None = None,
                 collision_ratio: float = 0.7, collision_length: int = 2,
                 agent_radius_mark: float = 0.1, map_errors: str | ErrorModel | None = None,
                 **pointnav: Any) -> None:
        if "sensors" in pointnav:
            raise ValueError("IndoMapNav-v0 chooses its own sensors; drop sensors=")
        self.map_errors = (shipped_error_model(map_errors) if isinstance(map_errors, str)
                           else map_errors)
        self.task = IndoPointNavEnv(split, sensors=SENSORS, **pointnav)
        self.map_config = map_config or GlobalMapConfig()
        self.grid = global_grid(self.map_config)
        self.collision_ratio, self.collision_length = collision_ratio, int(collision_length)
        self.agent_radius_mark = float(agent_radius_mark)
        self.action_space = spaces.Discrete(ACTIONS)
        crop = spaces.Box(0, 255, (len(CHANNELS), CROP, CROP), np.uint8)
        self.observation_space = spaces.Dict({
            "map_fine": crop, "map_coarse": crop,
            "goal": spaces.Box(np.array([0.0, -1.0, -1.0], np.float32),
                               np.array([MAX_RANGE, 1.0, 1.0], np.float32),
                               dtype=np.float32),
            "prev_action": spaces.Box(0.0, 1.0, (ACTIONS + 1,), np.float32)})
        n = self.map_config.size
        self.global_map = new_global_map(self.map_config)
        self.bits = np.zeros((n, n), np.uint8)

    # --- gym API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        obs, info = self.task.reset(seed=seed, options=options)
        self.global_map[:] = 0.0
        self.bits[:] = 0
        self._pose: np.ndarray | None = None
        self._prev: int | None = None
        self._update(obs, None)
        return self._observation(obs), info

    def step(self, action: int | np.integer
             ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.task.step(action)
        self._update(obs, int(action))
        return self._observation(obs), reward, terminated, truncated, info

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
    def _update(self, obs: dict[str, np.ndarray], action: int | None) -> None:
        """Register this step's local map at the sensed pose, mark the trail and, after a
        forward step that barely moved, a collision patch; refresh ``bits`` where changed."""
        pose = np.asarray(obs["pose"], np.float64)
        if action == MOVE_FORWARD and self._pose is not None:
            moved = float(np.hypot(*(pose[:2] - self._pose[:2])))
            if moved < self.collision_ratio * self.task.config.forward_step:
                cells = collision_patch_cells(self.grid, pose, 1, self.collision_length,
                                              self.agent_radius_mark)
                self.bits[cells[:, 0], cells[:, 1]] |= 1 << CHANNELS.index("collisions")
        local = obs["local_map"]
        if self.map_errors is not None:
            local = self.map_errors.corrupt_frame(local)
        win = register_into(self.global_map, classes_to_channels(local), tuple(pose),
                            self.map_config)
        if win is not None:
            refresh_map_bits(self.bits[win], self.global_map[:, win[0], win[1]],
                             self.map_config.threshold, BITS_KEPT)
        start = pose[:2] if self._pose is None else self._pose[:2]
        mark_trail(self.bits, self.grid, start, pose[:2],
                   value=1 << CHANNELS.index("trail"))
        self._pose, self._prev = pose, action

    def layers(self, window: tuple[slice, slice] | None = None) -> np.ndarray:
        """(5, H, W) bool ``CHANNELS`` of the whole map, or of a (rows, cols) window."""
        win = window or (slice(None), slice(None))
        g = self.global_map[:, win[0], win[1]]
        obstacle = obstacle_mask(g, self.map_config.threshold)
        explored = explored_cells(g, self.map_config.threshold)
        return np.stack([obstacle, explored & ~obstacle, explored, self._plane("collisions", win),
                         self._plane("trail", win)])

    def _plane(self, channel: str, window: tuple[slice, slice] | None = None) -> np.ndarray:
        """Bool plane of a marked channel (collisions, trail), read from ``bits``."""
        win = window or (slice(None), slice(None))
        return (self.bits[win] & (1 << CHANNELS.index(channel))) != 0

    @property
    def trail(self) -> np.ndarray:
        """(size, size) bool: the cells the agent's centre has crossed."""
        return self._plane("trail")

    @property
    def collisions(self) -> np.ndarray:
        """(size, size) bool: the collision patches marked so far."""
        return self._plane("collisions")

    def _crop_bits(self, size: int, resolution: float) -> np.ndarray:
        """(size, size) uint8 crop of ``bits``, egocentric around the current pose."""
        m = egocentric_centre_matrix(self.grid, tuple(self._pose), size, resolution)
        return cv2.warpAffine(self.bits, m, (size, size),
                              flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def _observation(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        fine = unpack_planes(self._crop_bits(CROP, FINE_RESOLUTION), len(CHANNELS), 1)
        coarse = unpack_planes(self._crop_bits(CROP * COARSE_FACTOR, FINE_RESOLUTION),
                               len(CHANNELS), COARSE_FACTOR)
        rho, phi = float(obs["pointgoal_with_gps_compass"][0]), float(
            obs["pointgoal_with_gps_compass"][1])
        prev = np.zeros(ACTIONS + 1, np.float32)
        prev[ACTIONS if self._prev is None else self._prev] = 1.0
        return {"map_fine": fine, "map_coarse": coarse,
                "goal": np.array([rho, math.cos(phi), math.sin(phi)], np.float32),
                "prev_action": prev}


BITS_KEPT = (1 << CHANNELS.index("collisions")) | (1 << CHANNELS.index("trail"))
