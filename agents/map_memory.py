"""The agent's own map as a map-based policy sees it (``IndoMapNav-v0``'s observation, and the
``map_ppo`` agent's in the real env): a global map in the episode-start frame built from
local maps as the navigator builds it, the trail and collision marks, and egocentric crops at
two scales.

Each step :meth:`MapMemory.update` registers the local map at the sensed pose
(:func:`agents.global_map.register_into`, the navigator's map config), marks the centre's
trail (:func:`agents.global_map.mark_trail`) and, after a forward step that the pose saw move
less than ``collision_ratio`` x the step, a collision patch ahead
(:func:`agents.collision_marks.collision_patch_cells`, one cell wide).
:meth:`MapMemory.observation` gives:

    ``map_fine``   (5, 64, 64) uint8 in {0, 255}: egocentric crop at 0.05 m (3.2 m a side),
                   the agent at the centre facing up (row 0 ahead); channels ``CHANNELS``:
                   obstacle, free (explored, not obstacle), explored, collision marks, trail.
    ``map_coarse`` (5, 64, 64) uint8: the same at 0.2 m (12.8 m), each cell the OR of the 4 x 4
                   cells it covers of one 256 x 256 crop at 0.05 m (a thin wall survives the
                   coarser scale), whose centre 64 x 64 is ``map_fine``.
    ``goal``       (3,) float32: distance (m), cos and sin of the bearing (CCW from the
                   heading) of the goal, from ``pointgoal_with_gps_compass``.
    ``prev_action`` (5,) float32: one-hot of the previous action (0-3; last entry: none yet).

``global_map`` is the float map; ``bits`` holds the five channels as bit planes of one uint8
grid (the trail and collision marks only there), refreshed where a step changed the map, so
that a crop is one ``cv2.warpAffine``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from gymnasium import spaces

from agents.collision_marks import collision_patch_cells
from agents.global_map import (
    GlobalMapConfig,
    explored_cells,
    global_grid,
    mark_trail,
    new_global_map,
    obstacle_mask,
    register_into,
)
from agents.goal_field import FIELD_SIZE, field_crops
from agents.map_kernels import refresh_map_bits, unpack_planes
from pointnav_env.env import MOVE_FORWARD
from pointnav_env.sensors import MAX_RANGE
from pointnav_env.waypoint_env import egocentric_centre_matrix

CHANNELS = ("obstacle", "free", "explored", "collisions", "trail")
CROP = 64
FINE_RESOLUTION = 0.05
COARSE_FACTOR = 4  # coarse cells are 4 x 4 fine cells: 0.2 m
ACTIONS = 4
BITS_KEPT = (1 << CHANNELS.index("collisions")) | (1 << CHANNELS.index("trail"))


def observation_space(goal_field: bool = False) -> spaces.Dict:
    """The ``Dict`` space of :meth:`MapMemory.observation` (``goal_field``: a sixth channel)."""
    crop = spaces.Box(0, 255, (len(CHANNELS) + int(goal_field), CROP, CROP), np.uint8)
    return spaces.Dict({
        "map_fine": crop, "map_coarse": crop,
        "goal": spaces.Box(np.array([0.0, -1.0, -1.0], np.float32),
                           np.array([MAX_RANGE, 1.0, 1.0], np.float32), dtype=np.float32),
        "prev_action": spaces.Box(0.0, 1.0, (ACTIONS + 1,), np.float32)})


class MapMemory:
    """One episode's map; see the module docstring. ``forward_step`` (m) is the task's."""

    def __init__(self, map_config: GlobalMapConfig | None = None, *, forward_step: float = 0.25,
                 collision_ratio: float = 0.7, collision_length: int = 2,
                 agent_radius_mark: float = 0.1, goal_field: bool = False) -> None:
        self.goal_field = bool(goal_field)
        self.map_config = map_config or GlobalMapConfig()
        self.grid = global_grid(self.map_config)
        self.forward_step = float(forward_step)
        self.collision_ratio, self.collision_length = collision_ratio, int(collision_length)
        self.agent_radius_mark = float(agent_radius_mark)
        n = self.map_config.size
        self.global_map = new_global_map(self.map_config)
        self.bits = np.zeros((n, n), np.uint8)
        self.reset()

    def reset(self) -> None:
        """An empty map for a new episode."""
        self.global_map[:] = 0.0
        self.bits[:] = 0
        self.pose: np.ndarray | None = None
        self.prev_action: int | None = None

    def update(self, local_channels: np.ndarray, pose: np.ndarray, action: int | None) -> None:
        """Register this step's (2, 128, 128) ``[P(occ | exp), P(exp)]`` local map at the
        sensed ``pose`` (x, y, yaw; episode-start frame, m and rad) reached by ``action``
        (None at the episode start), mark the trail and, after a forward step that barely
        moved, a collision patch; refresh ``bits`` where changed."""
        pose = np.asarray(pose, np.float64)
        if action == MOVE_FORWARD and self.pose is not None:
            moved = float(np.hypot(*(pose[:2] - self.pose[:2])))
            if moved < self.collision_ratio * self.forward_step:
                cells = collision_patch_cells(self.grid, pose, 1, self.collision_length,
                                              self.agent_radius_mark)
                self.bits[cells[:, 0], cells[:, 1]] |= 1 << CHANNELS.index("collisions")
        win = register_into(self.global_map, local_channels, tuple(pose), self.map_config)
        if win is not None:
            refresh_map_bits(self.bits[win], self.global_map[:, win[0], win[1]],
                             self.map_config.threshold, BITS_KEPT)
        start = pose[:2] if self.pose is None else self.pose[:2]
        mark_trail(self.bits, self.grid, start, pose[:2], value=1 << CHANNELS.index("trail"))
        self.pose, self.prev_action = pose, action

    def layers(self, window: tuple[slice, slice] | None = None) -> np.ndarray:
        """(5, H, W) bool ``CHANNELS`` of the whole map, or of a (rows, cols) window."""
        win = window or (slice(None), slice(None))
        g = self.global_map[:, win[0], win[1]]
        obstacle = obstacle_mask(g, self.map_config.threshold)
        explored = explored_cells(g, self.map_config.threshold)
        return np.stack([obstacle, explored & ~obstacle, explored, self.plane("collisions", win),
                         self.plane("trail", win)])

    def plane(self, channel: str, window: tuple[slice, slice] | None = None) -> np.ndarray:
        """Bool plane of a marked channel (collisions, trail), read from ``bits``."""
        win = window or (slice(None), slice(None))
        return (self.bits[win] & (1 << CHANNELS.index(channel))) != 0

    def _crop_bits(self, size: int, resolution: float) -> np.ndarray:
        """(size, size) uint8 crop of ``bits``, egocentric around the current pose."""
        m = egocentric_centre_matrix(self.grid, tuple(self.pose), size, resolution)
        return cv2.warpAffine(self.bits, m, (size, size),
                              flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def _with_goal_field(self, field_bits: np.ndarray, pointgoal: np.ndarray,
                         fine: np.ndarray, coarse: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``fine`` and ``coarse`` with the goal-distance field (:mod:`agents.goal_field`) of
        the (FIELD_SIZE * 4)^2 egocentric crop ``field_bits`` appended as a channel."""
        planes = unpack_planes(field_bits, len(CHANNELS), COARSE_FACTOR)
        blocked = (planes[CHANNELS.index("obstacle")] > 0) | (
            planes[CHANNELS.index("collisions")] > 0)
        f_fine, f_coarse = field_crops(blocked, pointgoal, CROP, CROP,
                                       CROP // COARSE_FACTOR)
        return np.concatenate([fine, f_fine[None]]), np.concatenate([coarse, f_coarse[None]])

    def observation(self, pointgoal: np.ndarray) -> dict[str, np.ndarray]:
        """The policy's observation (module docstring) for the ``pointgoal_with_gps_compass``
        reading (distance m, bearing rad CCW)."""
        if self.pose is None:
            raise RuntimeError("update() the map at least once before observation()")
        side = CROP * COARSE_FACTOR  # 12.8 m at 0.05 m
        if self.goal_field:  # 25.6 m, whose centre is the 12.8 m crop
            field_bits = self._crop_bits(FIELD_SIZE * COARSE_FACTOR, FINE_RESOLUTION)
            lo = (len(field_bits) - side) // 2
            big = field_bits[lo:lo + side, lo:lo + side]
        else:
            big = self._crop_bits(side, FINE_RESOLUTION)
        lo = (side - CROP) // 2
        fine = unpack_planes(big[lo:lo + CROP, lo:lo + CROP], len(CHANNELS), 1)  # its centre
        coarse = unpack_planes(big, len(CHANNELS), COARSE_FACTOR)
        if self.goal_field:
            fine, coarse = self._with_goal_field(field_bits, pointgoal, fine, coarse)
        rho, phi = float(pointgoal[0]), float(pointgoal[1])
        prev = np.zeros(ACTIONS + 1, np.float32)
        prev[ACTIONS if self.prev_action is None else self.prev_action] = 1.0
        return {"map_fine": fine, "map_coarse": coarse,
                "goal": np.array([rho, math.cos(phi), math.sin(phi)], np.float32),
                "prev_action": prev}
