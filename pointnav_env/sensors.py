"""Sensors: each has a uuid and an observation space and reads the simulator.

``rgb`` (H, W, 3) uint8; ``depth`` (H, W, 1) float32 metres; ``pointgoal_with_gps_compass``
(2,) float32 (distance m, angle rad CCW in the agent frame); ``pose`` (3,) float32 (x, y,
yaw) in the episode's start frame (x ahead of the start heading, y to its left);
``local_map`` and ``visible_map`` (128, 128) uint8 in {0 unknown, 1 occupied, 2 free}.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from pointnav_env import se2
from pointnav_env.conventions import LOCAL_MAP_SIZE, MAX_DEPTH

if TYPE_CHECKING:
    from pointnav_env.episodes import PointNavEpisode
    from pointnav_env.simulator import Simulator

MAX_RANGE = 1000.0  # bound used for positions in observation spaces, m


class Sensor:
    """Base class: subclasses set ``uuid`` and implement ``space`` and ``observe``."""

    uuid: str = ""
    uses_depth: bool = False  # reads the depth frame (so the simulator reads it back)

    def space(self, sim: Simulator) -> spaces.Box:
        raise NotImplementedError

    def observe(self, sim: Simulator, episode: PointNavEpisode) -> np.ndarray:
        raise NotImplementedError


class RGBSensor(Sensor):
    uuid = "rgb"

    def space(self, sim):
        return spaces.Box(0, 255, (sim.config.height, sim.config.width, 3), np.uint8)

    def observe(self, sim, episode):
        return sim.frame(depth=False)[0].copy()  # cached per pose; callers keep their copy


class DepthSensor(Sensor):
    uuid = "depth"
    uses_depth = True

    def space(self, sim):
        return spaces.Box(0.0, MAX_DEPTH, (sim.config.height, sim.config.width, 1), np.float32)

    def observe(self, sim, episode):
        return np.clip(sim.frame()[1], 0.0, MAX_DEPTH)[..., None]


def goal_in_agent_frame(x: float, y: float, yaw: float, goal_xy) -> np.ndarray:
    """(rho, phi): distance (m) and angle (rad, CCW, 0 = straight ahead) of a world point
    seen from pose (x, y, yaw)."""
    return se2.polar_in_frame((x, y, yaw), goal_xy).astype(np.float32)


class PointGoalSensor(Sensor):
    uuid = "pointgoal_with_gps_compass"

    def space(self, sim):
        return spaces.Box(np.array([0.0, -math.pi], np.float32),
                          np.array([MAX_RANGE, math.pi], np.float32), dtype=np.float32)

    def observe(self, sim, episode):
        a = sim.agent
        return goal_in_agent_frame(a.x, a.y, a.yaw, episode.goal_position)


def pose_in_start_frame(x: float, y: float, yaw: float, start: tuple[float, float, float]
                        ) -> np.ndarray:
    """(x, y, yaw) of a world pose relative to a start pose (x ahead, y left), float32."""
    return se2.relative(start, (x, y, yaw)).astype(np.float32)


def episode_start(episode) -> tuple[float, float, float]:
    """(x, y, yaw) of an episode's start: the origin of the ``pose`` sensor's frame."""
    return (episode.start_position[0], episode.start_position[1], episode.start_yaw)


class PoseSensor(Sensor):
    uuid = "pose"

    def space(self, sim):
        return spaces.Box(np.array([-MAX_RANGE, -MAX_RANGE, -math.pi], np.float32),
                          np.array([MAX_RANGE, MAX_RANGE, math.pi], np.float32), dtype=np.float32)

    def observe(self, sim, episode):
        a = sim.agent
        x, y, yaw = (a.x, a.y, a.yaw) if sim.estimated_pose is None else sim.estimated_pose
        return pose_in_start_frame(x, y, yaw, episode_start(episode))


class LocalMapSensor(Sensor):
    """The amodal ground-truth layout (thesis ch. 5)."""

    uuid = "local_map"

    def space(self, sim):
        return spaces.Box(0, 2, (LOCAL_MAP_SIZE, LOCAL_MAP_SIZE), np.uint8)

    def observe(self, sim, episode):
        from pointnav_env.local_maps import amodal_local_map_packed

        b, a = sim.bundle, sim.agent
        return amodal_local_map_packed(b.fine_label_layers, b.fine.grid, (a.x, a.y, a.yaw))


class VisibleMapSensor(Sensor):
    """The visible-only layout projected from the depth image (what ANS predicts)."""

    uuid = "visible_map"
    uses_depth = True

    def space(self, sim):
        return spaces.Box(0, 2, (LOCAL_MAP_SIZE, LOCAL_MAP_SIZE), np.uint8)

    def observe(self, sim, episode):
        from pointnav_env.local_maps import visible_local_map

        return visible_local_map(sim.frame()[1], hfov_deg=sim.config.hfov_deg,
                                 camera_height=sim.config.camera_height)


SENSORS: dict[str, Callable[[], Sensor]] = {
    cls.uuid: cls for cls in (RGBSensor, DepthSensor, PointGoalSensor, PoseSensor,
                              LocalMapSensor, VisibleMapSensor)
}


def make_sensors(names) -> list[Sensor]:
    """Sensors by uuid; an unknown name raises ``ValueError`` listing the valid ones."""
    out = []
    for n in names:
        if n not in SENSORS:
            raise ValueError(f"unknown sensor {n!r}; valid sensors: {', '.join(SENSORS)}")
        out.append(SENSORS[n]())
    if len({s.uuid for s in out}) != len(out):
        raise ValueError(f"sensor listed twice in {list(names)}")
    return out
