"""The OccAnt-style PointNav agent (REFERENCE section 5, noise-free setting).

Each step: the mapper predicts a local map, :func:`agents.global_map.register` warps it into
the allocentric global map (the episode's start frame, 961 x 961 at 0.05 m) with the pose
sensor, A* plans on the planning map toward the goal, a local goal 0.25 m along the path is
chosen and the local policy steers to it.

Rules: 3 initial in-place turns; STOP when the estimated goal is within 0.15 m (OccAnt: 0.2;
see ``NavigatorConfig.stop_distance``); replan every
25 steps, when the local goal is reached or becomes occupied, or after a collision; a
forward step that moved less than 0.7 x its length marks a collision patch ahead (2 cells
long, 1 wide, 2 wider per further consecutive collision, up to 9); when planning fails, the
local goal is a free explored cell within 0.5 m, at random among the 10 closest to the goal
(here: among those the planning map lets it reach; when there is none, the collision marks
are cleared once, since the agent has boxed itself in).

Observations read: ``pose`` (x, y, yaw in the start frame; noisy odometry in the noisy
setting), ``pointgoal_with_gps_compass`` (rho, phi; read at the first step only, so the goal
is then tracked with the pose, as with a point goal given once) and whatever the mapper needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from agents.global_map import GlobalMapConfig, global_grid, probs_to_channels, register
from agents.local_policy import MOVE_FORWARD, TURN_LEFT, HeuristicLocalPolicy, LocalPolicy
from agents.mappers import Mapper
from agents.planning import PlanConfig, Planner
from agents.pose_correction import PoseCorrectionConfig, compose_increment, match_pose
from pointnav_env.conventions import FORWARD_STEP, TURN_ANGLE_DEG
from pointnav_env.measures import STOP



@dataclass(frozen=True)
class NavigatorConfig:
    forward_step: float = FORWARD_STEP       # m, the env's
    turn_angle_deg: float = TURN_ANGLE_DEG   # the env's
    # m, STOP when the goal estimate is this close: 0.2 m in OccAnt, less a margin because the
    # success check measures a geodesic on a 5 cm grid, which reads up to ~2 cm more than the
    # straight line (0.2 m stopped 5 of 90 oracle episodes at 0.20-0.21 m)
    stop_distance: float = 0.15
    initial_turns: int = 3
    replan_every: int = 25
    local_goal_distance: float = 0.25        # m along the path
    reach_distance: float = 0.15             # m, the local goal counts as reached
    collision_ratio: float = 0.7             # a forward step shorter than this x step collided
    collision_length: int = 2                # cells
    collision_width_step: int = 2            # cells wider per consecutive collision
    collision_width_max: int = 9
    agent_radius: float = 0.1                # m, for the visited mask and the patch offset
    map: GlobalMapConfig = field(default_factory=GlobalMapConfig)
    plan: PlanConfig = field(default_factory=PlanConfig)
    # correct the odometry each step by matching the local map against the global map
    # (agents.pose_correction; off by default, for the noisy setting)
    pose_correction: bool = False
    pose_search: PoseCorrectionConfig = field(default_factory=PoseCorrectionConfig)


@dataclass
class NavigatorState:
    """Everything the navigator carries between steps of one episode."""

    global_map: np.ndarray                   # (2, N, N) P(occupied | explored), P(explored)
    visited: np.ndarray                      # (N, N) bool, cells the agent stood on
    collisions: np.ndarray                   # (N, N) bool, cells marked by collisions
    step: int = 0
    pose: np.ndarray | None = None           # (3,) x, y, yaw (start frame), as used
    sensed_pose: np.ndarray | None = None    # (3,) the pose sensor's last reading
    last_action: int | None = None
    goal_xy: np.ndarray | None = None        # (2,) m, start frame
    local_goal: np.ndarray | None = None     # (2,) m, start frame
    path: np.ndarray | None = None           # (K, 2) cells of the last plan
    steps_since_plan: int = 0
    collision_width: int = 0                 # 0: no consecutive collision yet
    replan: bool = True
    plan_failures: int = 0
    last_local_map: np.ndarray | None = None  # (3, 128, 128) the mapper's last prediction


class Navigator:
    """``reset()`` at the start of an episode, then ``act(observation) -> action``."""

    def __init__(self, mapper: Mapper, config: NavigatorConfig | None = None,
                 local_policy: LocalPolicy | None = None, seed: int = 0) -> None:
        self.mapper = mapper
        self.config = config or NavigatorConfig()
        self.grid = global_grid(self.config.map)
        self.planner = Planner(self.grid, self.config.plan)
        self.local_policy = local_policy or HeuristicLocalPolicy(self.config.turn_angle_deg)
        self.seed = int(seed)
        self.episodes = 0
        self.reset()

    def reset(self) -> None:
        n = self.config.map.size
        self.state = NavigatorState(np.zeros((2, n, n), np.float32), np.zeros((n, n), bool),
                                    np.zeros((n, n), bool))
        self.rng = np.random.default_rng([self.seed, self.episodes])
        self.episodes += 1

    # --- one step ---------------------------------------------------------------------
    def act(self, observation: dict[str, np.ndarray]) -> int:
        st = self.state
        sensed = np.asarray(observation["pose"], np.float64)
        local = self.mapper.predict(observation)
        pose = self._estimate_pose(sensed, local)
        self._check_collision(pose, sensed)
        st.pose, st.sensed_pose = pose, sensed
        if st.goal_xy is None:  # the point goal is read once; then odometry tracks it
            st.goal_xy = goal_from_observation(pose, observation["pointgoal_with_gps_compass"])
        self._update_map(local)
        st.step += 1
        action = self._choose(pose)
        st.last_action = action
        return action

    def _choose(self, pose: np.ndarray) -> int:
        st, cfg = self.state, self.config
        if st.step <= cfg.initial_turns:
            return TURN_LEFT
        if np.hypot(*(st.goal_xy - pose[:2])) < cfg.stop_distance:
            return STOP
        if self._needs_plan(pose):
            self._plan(pose)
        if st.local_goal is None:
            return TURN_LEFT  # nothing reachable known yet: look around
        st.steps_since_plan += 1
        return self.local_policy.act(pose, st.local_goal, self._policy_context())

    def _policy_context(self) -> dict:
        return {"state": self.state, "grid": self.grid, "planner": self.planner}

    # --- map ----------------------------------------------------------------------------
    def _estimate_pose(self, sensed: np.ndarray, local: np.ndarray) -> np.ndarray:
        """The sensor's pose, or with ``pose_correction`` the corrected pose advanced by the
        sensor's increment and matched against the map built so far."""
        st = self.state
        if not self.config.pose_correction or st.pose is None:
            return sensed
        predicted = compose_increment(st.pose, st.sensed_pose, sensed)
        return match_pose(st.global_map, self.grid, local, predicted, self.config.pose_search)

    def _update_map(self, local: np.ndarray) -> None:
        st = self.state
        st.last_local_map = local
        st.global_map = register(st.global_map, probs_to_channels(local), tuple(st.pose),
                                 self.config.map)
        self._mark_disk(st.visited, st.pose[:2], self.config.agent_radius)

    def _mark_disk(self, mask: np.ndarray, xy: np.ndarray, radius: float) -> None:
        r = self.grid.resolution
        k = int(math.ceil(radius / r))
        offs = np.array([(i, j) for i in range(-k, k + 1) for j in range(-k, k + 1)
                         if (i * r) ** 2 + (j * r) ** 2 <= radius ** 2 + 1e-9])
        cells = self.grid.world_to_cell(np.asarray(xy))[None] + offs
        inside = self.grid.contains(cells)
        mask[cells[inside, 0], cells[inside, 1]] = True

    # --- collisions -----------------------------------------------------------------------
    def _check_collision(self, pose: np.ndarray, sensed: np.ndarray) -> None:
        """A forward step the sensor saw as short marks a patch ahead of ``pose``."""
        st, cfg = self.state, self.config
        if st.last_action != MOVE_FORWARD or st.pose is None:
            return
        moved = float(np.hypot(*(sensed[:2] - st.sensed_pose[:2])))
        if moved >= cfg.collision_ratio * cfg.forward_step:
            st.collision_width = 0
            return
        st.collision_width = (1 if st.collision_width == 0 else
                              min(cfg.collision_width_max, st.collision_width + cfg.collision_width_step))
        mark_collision_patch(st.collisions, self.grid, pose, st.collision_width,
                             cfg.collision_length, cfg.agent_radius)
        st.replan = True

    # --- planning -------------------------------------------------------------------------
    def _needs_plan(self, pose: np.ndarray) -> bool:
        st, cfg = self.state, self.config
        if st.replan or st.local_goal is None or st.steps_since_plan >= cfg.replan_every:
            return True
        if np.hypot(*(st.local_goal - pose[:2])) < cfg.reach_distance:
            return True
        return self.planner.is_blocked(st, st.local_goal)

    def _plan(self, pose: np.ndarray) -> None:
        st = self.state
        st.replan, st.steps_since_plan = False, 0
        path = self.planner.plan(st, pose[:2], st.goal_xy)
        st.path = path
        if path is not None:
            st.local_goal = self.planner.local_goal(path, pose[:2], self.config.local_goal_distance,
                                                    st.goal_xy)
            return
        st.plan_failures += 1
        recovery = self.planner.recovery_goal(st, pose[:2], st.goal_xy, self.rng)
        if recovery is None and st.collisions.any():
            # boxed in by its own collision marks: forget them (our addition; OccAnt has no
            # rule for this) and try again
            st.collisions[:] = False
            recovery = self.planner.recovery_goal(st, pose[:2], st.goal_xy, self.rng)
        st.local_goal, st.path = recovery if recovery is not None else (None, None)


def goal_from_observation(pose: np.ndarray, pointgoal: np.ndarray) -> np.ndarray:
    """Goal (x, y) in the start frame from the pose (x, y, yaw) and (rho, phi) relative to
    the agent (phi CCW from the heading)."""
    rho, phi = float(pointgoal[0]), float(pointgoal[1])
    a = float(pose[2]) + phi
    return np.array([pose[0] + rho * math.cos(a), pose[1] + rho * math.sin(a)])


def mark_collision_patch(collisions: np.ndarray, grid, pose: np.ndarray, width: int,
                         length: int, agent_radius: float) -> None:
    """Mark ``length`` x ``width`` cells just ahead of the agent (centred on its heading,
    the first one cell beyond its radius) as collision cells, in place."""
    r = grid.resolution
    x, y, yaw = (float(v) for v in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    fwd = agent_radius + (np.arange(length) + 1.0) * r
    lat = (np.arange(width) - (width - 1) / 2) * r
    f, l = np.meshgrid(fwd, lat, indexing="ij")
    pts = np.stack([x + c * f - s * l, y + s * f + c * l], -1).reshape(-1, 2)
    cells = grid.world_to_cell(pts)
    inside = grid.contains(cells)
    collisions[cells[inside, 0], cells[inside, 1]] = True

