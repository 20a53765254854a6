"""`IndoPointNavEnv`: Habitat-style PointGoal navigation as a Gymnasium env."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pointnav_env.actions import ACTION_NAMES, Action, nominal_motion
from pointnav_env.conventions import (
    AGENT_HEIGHT,
    AGENT_RADIUS,
    CAMERA_HEIGHT,
    FORWARD_STEP,
    HFOV_DEG,
    SUCCESS_DISTANCE,
    TURN_ANGLE_DEG,
    wrap_angle,
)
from pointnav_env.episode_source import EpisodeGenerator, EpisodeList
from pointnav_env.episodes import EpisodeRules, PointNavEpisode
from pointnav_env.habitat_dataset import ALL_SCENES, check_scene_files, load_dataset
from pointnav_env.measures import STOP, Measure, default_measures
from pointnav_env.noise import NoiseConfig, Odometry, actuation_delta
from pointnav_env.scene_sets import HABITAT_FILES, SceneFileOptions, is_house_id, split_scene_ids
from pointnav_env.sensors import make_sensors
from pointnav_env.simulator import MoveResult, SimConfig, Simulator

MOVE_FORWARD, TURN_LEFT, TURN_RIGHT = Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT
DEFAULT_SENSORS = ("rgb", "pointgoal_with_gps_compass", "pose")
STEP_PENALTY, SUCCESS_REWARD = 0.01, 2.5


class IndoPointNavEnv(gym.Env):
    """PointGoal navigation in procedurally generated houses or user scene files.

    ## Description
    The agent (a 0.1 m-radius, 1.5 m-tall cylinder with a camera at 1.25 m, 90 deg HFOV)
    starts at a random pose in a house and must reach a goal point given relative to
    itself, then call STOP within 0.2 m (geodesic) of it. Episodes follow Habitat's
    PointNav generator rules and are split easy (< 5 m geodesic), medium (5-10 m), hard.

    ## Action Space
    ``Discrete(4)``: 0 STOP, 1 MOVE_FORWARD (0.25 m), 2 TURN_LEFT (10 deg), 3 TURN_RIGHT
    (10 deg). A forward step stops at the first obstacle (``info["collided"]``); with
    ``allow_sliding=True`` it slides along it.

    ## Observation Space
    ``Dict`` of the chosen ``sensors``: ``rgb`` (H, W, 3) uint8; ``depth`` (H, W, 1)
    float32 m; ``pointgoal_with_gps_compass`` (2,) float32 (distance m, angle rad CCW);
    ``pose`` (3,) float32 (x, y, yaw) in the start frame, ground truth; ``local_map``
    (128, 128) uint8 amodal ground-truth layout (0 unknown, 1 occupied, 2 free; 3.2 m x
    3.2 m ahead, agent at the bottom-centre); ``visible_map`` (128, 128) uint8, the
    visible-only layout projected from depth.

    ## Rewards
    Habitat's: the decrease of the geodesic distance to the goal, minus 0.01 per step, plus
    2.5 on success.

    ## Starting State
    The episode's start position and heading (random heading for generated episodes).

    ## Episode End
    Terminated by STOP (successful or not); truncated after ``max_episode_steps`` = 500
    steps by the registered TimeLimit wrapper.

    ## Arguments
    split: "train" | "val" | "test" (disjoint procedural houses; also fills a ``{split}``
    template in ``episodes``); num_scenes: houses in the split (default 200 / 20 / 20);
    world: "v1" (tidy houses) or "v2" (doors, clutter, angled corners, photographed
    surfaces; :mod:`pointnav_env.scenes.house_v2`) for the split's houses;
    scenes: explicit scene ids or file paths instead of a split; episodes: an episode file
    or a Habitat dataset path (Habitat's ``DATA_PATH``: a PointNav-v1 json.gz, a split file
    with ``content/<scene>.json.gz`` beside it, or a ``{split}`` template; see
    :mod:`pointnav_env.habitat_dataset`), or a list of PointNavEpisode; scenes_dir: the
    folder scene ids resolve against (Habitat's ``SCENES_DIR``); content_scenes: scene
    names to keep (Habitat's ``CONTENT_SCENES``, default all); scene_frame: "habitat"
    (scene files read in their own frame, Y up, repaired: Habitat datasets) or "world"
    (up axis guessed, floor shifted to z = 0); default: what the episode file says, else
    "world"; scene_up: a scene file's up axis for the "habitat" frame (default "y");
    max_triangles: decimate scene files larger than this (scans; default: never);
    scene_cache: scene bundles kept in memory (default 4; a house built again costs ~0.5 s);
    image_size: int or (height, width) (default 128); hfov_deg; sensors;
    agent_radius, agent_height, camera_height, forward_step, turn_angle_deg,
    success_distance; allow_sliding; actuation_noise, odometry_noise (multipliers of the
    LoCoBot actuation model and of the odometry noise in ``pose``, 0 = off; see
    :mod:`pointnav_env.noise`); episodes_per_scene; balanced (cycle difficulties);
    episode_rules; catalog ("auto" uses the Sweet Home 3D furniture if installed, "none",
    or a path); render_mode ("rgb_array").

    ## Registered Configurations
    ``IndoPointNav-v0``: the defaults above, ``max_episode_steps=500``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(self, split: str = "train", *, num_scenes: int | None = None,
                 scenes: Sequence[str] | None = None,
                 episodes: str | Path | Sequence[PointNavEpisode] | None = None,
                 image_size: int | tuple[int, int] = 128, hfov_deg: float = HFOV_DEG,
                 sensors: Sequence[str] = DEFAULT_SENSORS, agent_radius: float = AGENT_RADIUS,
                 agent_height: float = AGENT_HEIGHT, camera_height: float = CAMERA_HEIGHT,
                 forward_step: float = FORWARD_STEP, turn_angle_deg: float = TURN_ANGLE_DEG,
                 success_distance: float = SUCCESS_DISTANCE, allow_sliding: bool = False,
                 episodes_per_scene: int = 10, balanced: bool = False,
                 episode_rules: EpisodeRules | None = None, catalog: str = "auto",
                 shuffle_episodes: bool = False, render_mode: str | None = None,
                 actuation_noise: float = 0.0, odometry_noise: float = 0.0,
                 scenes_dir: str | Path | None = None,
                 content_scenes: Sequence[str] = (ALL_SCENES,),
                 scene_frame: str | None = None, scene_up: str = "y",
                 max_triangles: int | None = None, world: str = "v1",
                 scene_cache: int = 4) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: "
                             f"{self.metadata['render_modes']} or None")
        h, w = (image_size, image_size) if isinstance(image_size, int) else image_size
        self.render_mode = render_mode
        self._source, file_frame = self._make_source(
            split, num_scenes, scenes, episodes, episodes_per_scene, balanced,
            episode_rules or EpisodeRules(), shuffle_episodes, scenes_dir, content_scenes, world)
        frame = scene_frame or file_frame
        if frame not in ("habitat", "world"):
            raise ValueError(f"unknown scene_frame {frame!r}; valid: habitat, world")
        files = (SceneFileOptions(up=scene_up, keep_frame=True, repair=HABITAT_FILES.repair,
                                  max_triangles=max_triangles)
                 if frame == "habitat" else SceneFileOptions(max_triangles=max_triangles))
        self.config = SimConfig(width=int(w), height=int(h), hfov_deg=hfov_deg,
                                agent_radius=agent_radius, agent_height=agent_height,
                                camera_height=camera_height, forward_step=forward_step,
                                turn_angle_deg=turn_angle_deg, allow_sliding=allow_sliding,
                                scene_files=files, scene_cache=int(scene_cache))
        self.success_distance = float(success_distance)
        self.noise = NoiseConfig(actuation=float(actuation_noise), odometry=float(odometry_noise))
        self._odometry = Odometry(self.noise.odometry) if self.noise.odometry > 0 else None
        self._sim = Simulator(self.config, catalog)
        self._sensors = make_sensors(sensors)
        self._sim.depth_wanted = any(s.uses_depth for s in self._sensors)
        self.observation_space = spaces.Dict({s.uuid: s.space(self._sim) for s in self._sensors})
        self.action_space = spaces.Discrete(4)
        self._measures: list[Measure] = default_measures(self.success_distance)
        self.episode: PointNavEpisode | None = None
        self._done = True
        self._trajectory: list[tuple[float, float]] = []
        self._path: np.ndarray | None = None
        self._render_base: tuple[str, np.ndarray] | None = None

    @staticmethod
    def _make_source(split, num_scenes, scenes, episodes, per_scene, balanced, rules, shuffle,
                     scenes_dir, content_scenes, world):
        """The episode source and the scene frame its file declares ("world" if none)."""
        if isinstance(episodes, (str, Path)):
            data = load_dataset(episodes, scenes_dir, split, content_scenes)
            return EpisodeList(data.episodes, shuffle=shuffle), data.scene_frame
        if episodes is not None:
            eps = list(episodes)
            check_scene_files(eps, scenes_dir)
            return EpisodeList(eps, shuffle=shuffle), "world"
        ids = list(scenes) if scenes is not None else split_scene_ids(split, num_scenes, world)
        for sid in ids:
            if not is_house_id(sid) and not Path(sid).exists():
                raise FileNotFoundError(f"scene file {sid!r} does not exist; pass existing "
                                        "paths or 'house/<seed>' / 'house_v2/<seed>' ids")
        return EpisodeGenerator(ids, rules, per_scene, balanced), "world"

    # --- Gymnasium API ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self._source.restart()
        options = options or {}
        if "episode" in options:
            episode = options["episode"]
        else:
            episode = self._source.next(self.np_random,
                                        lambda sid: self._sim.load_scene(sid).navmap)
        self._start(episode)
        return self._observe(), self._info(MoveResult(0.0, False))

    def _start(self, episode: PointNavEpisode) -> None:
        bundle = self._sim.load_scene(episode.scene_id, episode.start_position[2])
        start, goal = episode.start_position[:2], episode.goal_position[:2]
        if not bundle.navmap.is_navigable(start):
            raise ValueError(f"episode {episode.episode_id!r}: start {start} is not navigable "
                             f"in scene {episode.scene_id!r}")
        if math.isinf(bundle.navmap.geodesic_distance(start, goal)):
            raise ValueError(f"episode {episode.episode_id!r}: goal {goal} is unreachable from "
                             f"the start in scene {episode.scene_id!r}")
        self.episode = episode
        self._sim.set_agent(start[0], start[1], episode.start_yaw)
        if self._odometry is not None:
            self._odometry.reset(start[0], start[1], episode.start_yaw)
            self._sim.estimated_pose = self._odometry.pose
        for m in self._measures:
            m.reset(self._sim, episode)
        self._done = False
        self._trajectory = [tuple(start)]
        self._path = None

    def step(self, action: int | np.integer
             ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("the episode has ended; call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}; valid actions: "
                             + ", ".join(f"{i} {n}" for i, n in enumerate(ACTION_NAMES)))
        action = int(action)
        before = self._measure("distance_to_goal")
        move = self._act(action)
        for m in self._measures:
            m.update(self._sim, self.episode, action, move)
        success = self._measure("success")
        reward = (before - self._measure("distance_to_goal") - STEP_PENALTY
                  + SUCCESS_REWARD * success)
        self._done = action == STOP
        self._trajectory.append((self._sim.agent.x, self._sim.agent.y))
        return self._observe(), float(reward), self._done, False, self._info(move)

    def _act(self, action: int) -> MoveResult:
        if not self.noise.enabled or action == STOP:
            return self._act_exact(action)
        a = self._sim.agent
        before = (a.x, a.y, a.yaw)
        if self.noise.actuation > 0:
            fwd, ang = nominal_motion(action, self.config.forward_step,
                                      math.radians(self.config.turn_angle_deg))
            move = self._sim.move_noisy(*actuation_delta(self.np_random, fwd, ang,
                                                         self.noise.actuation))
        else:
            move = self._act_exact(action)
        if self._odometry is not None:
            a = self._sim.agent
            self._sim.estimated_pose = self._odometry.update(before, (a.x, a.y, a.yaw),
                                                             self.np_random)
        return move

    def _act_exact(self, action: int) -> MoveResult:
        turn = math.radians(self.config.turn_angle_deg)
        if action == MOVE_FORWARD:
            return self._sim.move_forward()
        if action == TURN_LEFT:
            return self._sim.turn(turn)
        if action == TURN_RIGHT:
            return self._sim.turn(-turn)
        return MoveResult(0.0, False)

    def _measure(self, uuid: str):
        return next(m.value for m in self._measures if m.uuid == uuid)

    def _observe(self) -> dict[str, np.ndarray]:
        return {s.uuid: s.observe(self._sim, self.episode) for s in self._sensors}

    def _info(self, move: MoveResult) -> dict[str, Any]:
        info = {m.uuid: m.value for m in self._measures}
        info.update(collided=move.collided, episode_id=self.episode.episode_id,
                    scene_id=self.episode.scene_id)
        est = self._sim.estimated_pose
        if est is not None:  # noisy odometry: how far the pose sensor has drifted (m, deg)
            a = self._sim.agent
            info["odometry_error"] = float(math.hypot(est[0] - a.x, est[1] - a.y))
            info["odometry_heading_error"] = abs(math.degrees(wrap_angle(est[2] - a.yaw)))
        return info

    # --- helpers for agents and experiments --------------------------------------------
    @property
    def sim(self) -> Simulator:
        """The simulator (agent pose, scene bundle). Agents must not use it to cheat: it is
        for oracles, followers and evaluation."""
        return self._sim

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from pointnav_env.env_render import compose_frame, topdown_image

        if self.episode is None:
            raise RuntimeError("call reset() before render()")
        nav = self._sim.bundle.navmap
        if self._render_base is None or self._render_base[0] != self._sim.scene_id:
            self._render_base = (self._sim.scene_id, topdown_image(nav))
        if self._path is None:
            self._path = nav.shortest_path(self.episode.start_position[:2],
                                           self.episode.goal_position[:2])
        a = self._sim.agent
        rgb = self._sim.frame(depth=False)[0]
        return compose_frame(rgb, nav, self._render_base[1], (a.x, a.y, a.yaw),
                             self.episode.goal_position, self._path, self._trajectory,
                             height=max(256, self.config.height))

    def close(self) -> None:
        self._sim.close()
        super().close()
