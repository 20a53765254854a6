"""``IndoWaypoint-v0``: a render-free env for training local policies fast.

The same procedural houses, navigability (agent radius 0.1 m, 5 cm cells), motion rule,
action set and noise model as ``IndoPointNav-v0``, but nothing is rendered: the agent sees
what a local policy sees in the navigator.

Episode: a random navigable start and heading, and a local goal 0.25-1.25 m away (navigable,
reachable on a geodesic at most 1.5 x the straight line). It succeeds when the agent comes
within ``reach_distance`` (0.15 m) of the goal (terminated), and is truncated after
``max_steps`` (40).

Actions: ``Discrete(3)``: 0 MOVE_FORWARD, 1 TURN_LEFT, 2 TURN_RIGHT (the PointNav env's
actions 1-3; the navigator decides STOP itself).

Observation (``Dict``):
    ``map``  (1, 32, 32) float32 in {0, 1}: blocked cells (not navigable for the agent) in a
             1.6 m x 1.6 m egocentric crop at 5 cm, the agent at the centre facing up (row 0
             ahead). In the navigator the same crop comes from its planning map.
    ``goal`` (3,) float32: distance (m) to the local goal, cos and sin of its bearing (CCW
             from the heading).
    ``prev_action`` (4,) float32: one-hot of the previous action (last entry: none yet);
             all zeros with ``previous_action=False``.

Reward: progress in straight-line distance to the goal, -0.01 per step, -0.05 per collision,
+1 on reaching the goal.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pointnav_env import se2
from pointnav_env.actions import (
    MOVES,
    PREVIOUS_ACTION_SIZE,
    nominal_motion,
    previous_action_one_hot,
)
from pointnav_env.conventions import FORWARD_STEP, TURN_ANGLE_DEG, GridSpec, wrap_angle
from pointnav_env.navmap import NavMap
from pointnav_env.noise import actuation_delta
from pointnav_env.scene_sets import load_scene, split_scene_ids
from pointnav_env.simulator import displace

CROP = 32
CROP_RESOLUTION = 0.05


def egocentric_centre_matrix(grid: GridSpec, pose: tuple[float, float, float], size: int,
                             resolution: float) -> np.ndarray:
    """2 x 3 affine from crop pixels [col, row, 1] to ``grid`` pixels, the agent at the crop
    centre facing up (row 0 ahead, column growing to its right); for ``WARP_INVERSE_MAP``."""
    n, r = size, resolution
    ego = np.array([[0.0, -r, (n / 2 - 0.5) * r],     # forward
                    [-r, 0.0, (n / 2 - 0.5) * r],     # left
                    [0.0, 0.0, 1.0]])
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    to_world = np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])
    to_pix = np.vstack([grid.world_to_pixel_matrix(), [0.0, 0.0, 1.0]])
    return (to_pix @ to_world @ ego)[:2]


def blocked_crop(blocked: np.ndarray, grid: GridSpec, pose: tuple[float, float, float],
                 size: int = CROP, resolution: float = CROP_RESOLUTION) -> np.ndarray:
    """(1, size, size) float32 egocentric crop of a bool ``blocked`` grid (outside: blocked)."""
    m = egocentric_centre_matrix(grid, pose, size, resolution)
    out = cv2.warpAffine(blocked.view(np.uint8), m, (size, size),
                         flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=1)
    return out[None].astype(np.float32)


def goal_features(pose: tuple[float, float, float], goal_xy: np.ndarray) -> np.ndarray:
    """(3,) float32: distance and (cos, sin) of the bearing of ``goal_xy`` from ``pose``."""
    rho, bearing = se2.polar_in_frame(pose, goal_xy)
    return np.array([rho, math.cos(bearing), math.sin(bearing)], np.float32)


class WaypointEnv(gym.Env):
    """See the module docstring. ``navmaps`` (a list of :class:`NavMap`) replaces the
    split's houses (tests, custom scenes)."""

    metadata = {"render_modes": []}

    def __init__(self, split: str = "train", num_scenes: int = 20, *, catalog: str = "auto",
                 navmaps: list[NavMap] | None = None, min_goal: float = 0.25,
                 max_goal: float = 1.25, reach_distance: float = 0.15, max_steps: int = 40,
                 actuation_noise: float = 0.0, previous_action: bool = True,
                 forward_step: float = FORWARD_STEP, turn_angle_deg: float = TURN_ANGLE_DEG
                 ) -> None:
        self.navmaps = navmaps or [NavMap.from_mesh(load_scene(sid, catalog=catalog)
                                                    .combined_mesh(), floor_z=0.0)
                                   for sid in split_scene_ids(split, num_scenes)]
        self.blocked = [~nm.navigable for nm in self.navmaps]
        self.min_goal, self.max_goal = float(min_goal), float(max_goal)
        self.reach, self.max_steps = float(reach_distance), int(max_steps)
        self.noise, self.previous_action = float(actuation_noise), bool(previous_action)
        self.step_len, self.turn = float(forward_step), math.radians(turn_angle_deg)
        self.action_space = spaces.Discrete(3)
        self.observation_space = spaces.Dict({
            "map": spaces.Box(0.0, 1.0, (1, CROP, CROP), np.float32),
            "goal": spaces.Box(np.array([0.0, -1.0, -1.0], np.float32),
                               np.array([np.inf, 1.0, 1.0], np.float32), dtype=np.float32),
            "prev_action": spaces.Box(0.0, 1.0, (4,), np.float32)})
        self._k = 0

    # --- episodes ---------------------------------------------------------------------
    def _sample(self) -> tuple[np.ndarray, float, np.ndarray]:
        nm = self.navmaps[self._k]
        rng = self.np_random
        for _ in range(200):
            start = nm.sample_navigable_point(rng)
            d = rng.uniform(self.min_goal, self.max_goal)
            a = rng.uniform(-math.pi, math.pi)
            goal = start + d * np.array([math.cos(a), math.sin(a)])
            if nm.is_navigable(goal) and nm.island_of(goal) == nm.island_of(start):
                if nm.line_navigable(start, goal) or nm.geodesic_distance(start, goal) <= 1.5 * d:
                    return start, float(rng.uniform(-math.pi, math.pi)), goal
        raise RuntimeError("could not sample a waypoint episode; is the scene navigable?")

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self._k = int(self.np_random.integers(len(self.navmaps)))
        start, yaw, goal = self._sample()
        self.pose = (float(start[0]), float(start[1]), yaw)
        self.goal, self.steps, self.prev = goal, 0, None
        return self._obs(), {"distance": float(np.hypot(*(goal - start)))}

    def _obs(self) -> dict[str, np.ndarray]:
        prev = (previous_action_one_hot(self.prev) if self.previous_action
                else np.zeros(PREVIOUS_ACTION_SIZE, np.float32))
        return {"map": blocked_crop(self.blocked[self._k], self.navmaps[self._k].grid, self.pose),
                "goal": goal_features(self.pose, self.goal), "prev_action": prev}

    # --- stepping -----------------------------------------------------------------------
    def _move(self, action: int) -> bool:
        """Apply waypoint action ``action`` (its PointNav move ``MOVES[action]``); True when
        the move collided."""
        fwd, ang = nominal_motion(MOVES[action], self.step_len, self.turn)
        f, lat, dyaw = actuation_delta(self.np_random, fwd, ang, self.noise) if self.noise > 0 \
            else (fwd, 0.0, ang)
        (x, y, yaw), hit = displace(self.navmaps[self._k], self.pose, f, lat, dyaw, 0.01)
        self.pose = (x, y, float(wrap_angle(yaw)))
        return hit

    def step(self, action: int | np.integer
             ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}; valid: "
                             + ", ".join(f"{k} {m.name}" for k, m in enumerate(MOVES)))
        before = float(np.hypot(*(self.goal - np.array(self.pose[:2]))))
        hit = self._move(int(action))
        after = float(np.hypot(*(self.goal - np.array(self.pose[:2]))))
        self.steps, self.prev = self.steps + 1, TO_POINTNAV[int(action)]
        success = after < self.reach
        reward = before - after - 0.01 - 0.05 * hit + (1.0 if success else 0.0)
        truncated = not success and self.steps >= self.max_steps
        return self._obs(), reward, success, truncated, {"success": success, "collided": hit,
                                                         "distance": after}


#: env action -> PointNav action (MOVE_FORWARD, TURN_LEFT, TURN_RIGHT)
TO_POINTNAV = MOVES
