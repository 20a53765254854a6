"""The OccAnt-style PointNav agent (OccAnt, ECCV 2020, noise-free setting).

Each step: the mapper predicts a local map, :func:`agents.global_map.register` warps it into
the allocentric global map (the episode's start frame, 961 x 961 at 0.05 m) with the pose
sensor, A* plans on the planning map toward the goal, a local goal 0.25 m along the path is
chosen and the local policy steers to it.

Rules (OccAnt's navigator, OccAnt, ECCV 2020, with the details it leaves open chosen on
``train`` houses; docs/design.md "The agent"): 3 initial in-place turns (toward the goal's side);
STOP when the estimated goal
is within 0.15 m (OccAnt: 0.2; see ``NavigatorConfig.stop_distance``); the local goal is the
farthest point of the plan within 1 m in a straight line of sight (OccAnt: 0.25 m along the
plan; ``PlanConfig.local_goal_max = 0`` restores it); replan every 25 steps, when the local
goal is reached, or when the local goal, the straight way to it or the path just ahead stops
being traversable (a collision does not force a replan by itself). Collisions as in OccAnt: every
forward step updates the patch width (1 after a step that moved at least a cell, 2 wider, up
to 9, after one that moved less); a step shorter than 0.7 x its length marks a patch 2 cells
deep just ahead of the body; patches stay for the whole episode and block the planning map
everywhere, the goal square included. When planning fails, a recovery goal (a reachable
free explored cell 0.2-0.5 m away, at random among the 10 closest to the goal) is chosen at
most every 10 steps. A stuck detector (4 collisions within 40 steps, or no plan right
after a collision) escapes by retracing its own last forward moves for 0.5 m, else (stuck
only) to a recovery goal behind the collided heading.
An agent boxed in by its own marks (no plan, no recovery goal) forgets the marks older than
``forget_after`` steps.

Observations read: ``pose`` (x, y, yaw in the start frame; noisy odometry in the noisy
setting), ``pointgoal_with_gps_compass`` (rho, phi; read at the first step only, so the goal
is then tracked with the pose, as with a point goal given once) and whatever the mapper needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agents.collision_marks import collision_patch_cells, mark_collision_patch
from agents.global_map import global_grid, mark_trail, probs_to_channels, register
from agents.local_policy import (
    MOVE_FORWARD,
    TURN_LEFT,
    TURN_RIGHT,
    HeuristicLocalPolicy,
    LocalPolicy,
    PolicyContext,
    heading_error,
)
from agents.mappers import Mapper
from agents.navigator_config import POSE_ESTIMATORS, NavigatorConfig, navigator_config
from agents.planner import Planner
from agents.pose_estimation import PoseEstimator
from pointnav_env import se2
from pointnav_env.measures import STOP


@dataclass
class NavigatorState:
    """Everything the navigator carries between steps of one episode."""

    global_map: np.ndarray                   # (2, N, N) P(occupied | explored), P(explored)
    visited: np.ndarray                      # (N, N) bool, cells the agent's centre crossed
    collisions: np.ndarray                   # (N, N) bool, cells marked by collisions
    step: int = 0
    pose: np.ndarray | None = None           # (3,) x, y, yaw (start frame), as used
    sensed_pose: np.ndarray | None = None    # (3,) the pose sensor's last reading
    last_action: int | None = None
    goal_xy: np.ndarray | None = None        # (2,) m, start frame
    local_goal: np.ndarray | None = None     # (2,) m, start frame
    path: np.ndarray | None = None           # (K, 2) cells of the last plan
    steps_since_plan: int = 0
    collision_width: int = 1                 # OccAnt's patch width, cells
    plan_failures: int = 0
    mode: str = "plan"                       # plan | recovery | escape: what set the local goal
    mode_until: int = 0                      # step until which a recovery / escape goal holds
    last_recovery: int = -10 ** 9            # step of the last recovery goal
    collided: bool = False                   # the last forward step collided
    collision_steps: list[int] = field(default_factory=list)  # steps of recent collisions
    patches: list[tuple[int, np.ndarray]] = field(default_factory=list)  # (step, (K, 2) cells)
    escapes: int = 0
    initial_turn: int = TURN_LEFT            # the direction of the initial turns
    trail_xy: np.ndarray | None = None       # (2,) the last position marked as visited
    move_starts: list[np.ndarray] = field(default_factory=list)  # (2,) where forward moves began
    escape_queue: list[np.ndarray] = field(default_factory=list)  # waypoints still to retrace
    plans: int = 0                           # successful plans ...
    mapper_changed_plans: int = 0            # ... whose local goal the mapper's map changed
    mapper_cells: int = 0                    # summed over plans: mapper obstacle cells ...
    collision_cells: int = 0                 # ... and collision cells in the planning window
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
        cfg = self.config
        self.pose_estimator = PoseEstimator(cfg.pose_source, cfg.map, cfg.pose_search,
                                            cfg.depth_odometry, cfg.odometry_noise)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """A new episode. ``seed``: its randomness (recovery goals); ``None`` draws from the
        agent's seed and the count of episodes it has played."""
        n = self.config.map.size
        self.state = NavigatorState(np.zeros((2, n, n), np.float32), np.zeros((n, n), bool),
                                    np.zeros((n, n), bool))
        self.rng = np.random.default_rng([self.seed, self.episodes] if seed is None
                                         else [self.seed, int(seed)])
        self.episodes += 1
        self.pose_estimator.reset()

    # --- one step ---------------------------------------------------------------------
    def act(self, observation: dict[str, np.ndarray]) -> int:
        st = self.state
        sensed = np.asarray(observation["pose"], np.float64)
        local = self.mapper.predict(observation)
        pose = self._estimate_pose(sensed, local, observation)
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
        if st.step <= cfg.initial_turns:  # look around first, toward the goal's side
            if st.step == 1:
                st.initial_turn = (TURN_RIGHT if cfg.initial_turns_toward_goal
                                   and heading_error(pose, st.goal_xy) < 0 else TURN_LEFT)
            return st.initial_turn
        if np.hypot(*(st.goal_xy - pose[:2])) < cfg.stop_distance:
            return STOP
        if self._needs_plan(pose):
            self._plan(pose)
        if st.local_goal is None:
            return TURN_LEFT  # nothing reachable known yet: look around
        st.steps_since_plan += 1
        return self.local_policy.act(pose, st.local_goal, self._policy_context())

    def _policy_context(self) -> PolicyContext:
        state, planner = self.state, self.planner
        return PolicyContext(last_action=state.last_action,
                             blocked_window=lambda xy, half: planner.blocked_around(state, xy,
                                                                                    half))

    # --- map ----------------------------------------------------------------------------
    def _estimate_pose(self, sensed: np.ndarray, local: np.ndarray,
                       observation: dict[str, np.ndarray]) -> np.ndarray:
        """The pose this step acts on (:class:`agents.pose_estimation.PoseEstimator`; the
        scan sources match ``local`` against the navigator's global map)."""
        return self.pose_estimator.update(observation, local, self.state.global_map)

    def _update_map(self, local: np.ndarray) -> None:
        st = self.state
        st.last_local_map = local
        register(st.global_map, probs_to_channels(local), tuple(st.pose), self.config.map,
                 inplace=True)
        mark_trail(st.visited, self.grid,
                   st.trail_xy if st.trail_xy is not None else st.pose[:2], st.pose[:2])
        st.trail_xy = st.pose[:2].copy()

    # --- collisions -----------------------------------------------------------------------
    def _check_collision(self, pose: np.ndarray, sensed: np.ndarray) -> None:
        """After a forward step: update the patch width from how far the sensor saw it move,
        and mark a patch ahead of ``pose`` when it moved less than ``collision_ratio`` x the
        step (OccAnt)."""
        st, cfg = self.state, self.config
        st.collided = False
        if st.last_action != MOVE_FORWARD or st.pose is None:
            return
        moved = float(np.hypot(*(sensed[:2] - st.sensed_pose[:2])))
        st.collision_width = (1 if moved >= cfg.collision_moved_cell else
                              min(cfg.collision_width_max,
                                  st.collision_width + cfg.collision_width_step))
        if moved > 0.01:  # the way back: every forward move's start, partial ones included
            st.move_starts.append(st.pose[:2].copy())
            del st.move_starts[:-cfg.backtrack_keep]
        if moved >= cfg.collision_ratio * cfg.forward_step:
            return
        st.collided = True
        cells = collision_patch_cells(self.grid, pose, st.collision_width, cfg.collision_length,
                                      cfg.agent_radius)
        st.collisions[cells[:, 0], cells[:, 1]] = True
        st.patches.append((st.step, cells))
        st.collision_steps = [s for s in st.collision_steps if s > st.step - cfg.stuck_window]
        st.collision_steps.append(st.step)

    def _forget_old_collisions(self) -> bool:
        """Clear the collision marks older than ``forget_after`` steps; whether any went."""
        st = self.state
        keep = [(s, c) for s, c in st.patches if s > st.step - self.config.forget_after]
        if len(keep) == len(st.patches):
            return False
        st.patches = keep
        st.collisions[:] = False
        for _, cells in keep:
            st.collisions[cells[:, 0], cells[:, 1]] = True
        return True

    # --- planning -------------------------------------------------------------------------
    def _needs_plan(self, pose: np.ndarray) -> bool:
        st, cfg = self.state, self.config
        if st.local_goal is None or len(st.collision_steps) >= cfg.stuck_collisions:
            return True
        reached = np.hypot(*(st.local_goal - pose[:2])) < cfg.reach_distance
        if st.mode == "escape" and reached and st.escape_queue:  # the next retraced waypoint
            st.local_goal = st.escape_queue.pop(0)
            st.mode_until = st.step + cfg.recovery_every
            return False
        if st.mode != "plan":  # a recovery / escape goal holds until reached or expired
            return bool(reached or st.step >= st.mode_until)
        if st.steps_since_plan >= cfg.replan_every or reached:
            return True
        if self.planner.is_blocked(st, st.local_goal):
            return True
        if self.planner.config.local_goal_max > 0 and self.planner.segment_blocked(
                st, pose[:2], st.local_goal):
            return True
        return bool(st.collided and st.path is not None
                    and self.planner.path_blocked(st, st.path, pose[:2]))

    def _plan(self, pose: np.ndarray) -> None:
        st, cfg = self.state, self.config
        st.steps_since_plan = 0
        if len(st.collision_steps) >= cfg.stuck_collisions:  # stuck: back away
            st.collision_steps = []
            escape = self._backtrack_goal(pose)
            if escape is None:
                escape = self.planner.recovery_goal(st, pose[:2], st.goal_xy, self.rng,
                                                    away_from=float(pose[2]))
            if escape is not None:
                self._hold(escape, "escape")
                st.escapes += 1
                return
        path = self.planner.plan(st, pose[:2], st.goal_xy)
        if path is not None:
            st.path, st.mode = path, "plan"
            st.local_goal = self.planner.local_goal(path, pose[:2], cfg.local_goal_distance,
                                                    st.goal_xy)
            if cfg.measure_mapper:
                self._measure_mapper(pose)
            return
        st.plan_failures += 1
        if st.step - st.last_recovery < cfg.recovery_every and st.local_goal is not None:
            return  # keep heading for the last goal until a new recovery goal is due
        if st.collided:  # no way on right after a collision: wedged; retrace the way in
            back = self._backtrack_goal(pose)
            if back is not None:
                st.last_recovery = st.step
                self._hold(back, "escape")
                st.escapes += 1
                return
        recovery = self.planner.recovery_goal(st, pose[:2], st.goal_xy, self.rng)
        if recovery is None and self._forget_old_collisions():
            # boxed in by its own collision marks (our addition; OccAnt has no rule for this)
            recovery = self.planner.recovery_goal(st, pose[:2], st.goal_xy, self.rng)
        if recovery is None:
            st.local_goal, st.path = None, None
            return
        st.last_recovery = st.step
        self._hold(recovery, "recovery")

    def _measure_mapper(self, pose: np.ndarray) -> None:
        """Count the plan, the obstacle cells it saw by source, and whether the local goal
        would differ (> 0.1 m) on the collision marks alone: the mapper's share in steering."""
        st, cfg = self.state, self.config
        st.plans += 1
        st.mapper_cells += self.planner.last_cells[0]
        st.collision_cells += self.planner.last_cells[1]
        blind = self.planner.plan(st, pose[:2], st.goal_xy, use_map=False)
        changed = blind is None
        if blind is not None:  # both compared 0.25 m along their paths
            d = cfg.local_goal_distance
            other = self.planner.local_goal(blind, pose[:2], d, st.goal_xy, line_of_sight=False)
            near = self.planner.local_goal(st.path, pose[:2], d, st.goal_xy, line_of_sight=False)
            changed = bool(np.hypot(*(other - near)) > 0.1)
        st.mapper_changed_plans += int(changed)

    def _backtrack_goal(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Retrace the agent's own last forward moves, in reverse, for ``backtrack_distance``
        m: each reversed move runs along a segment the body has just crossed, the one way
        known to fit (a wedged agent finds none by planning). The waypoints are the moves'
        start points (queued in ``escape_queue``); returns the first, with no path."""
        st, cfg = self.state, self.config
        queue, here, total = [], pose[:2], 0.0
        while st.move_starts and total < cfg.backtrack_distance:
            p = st.move_starts.pop()
            total += float(np.hypot(*(p - here)))
            queue.append(p)
            here = p
        if not queue:
            return None
        st.escape_queue = queue[1:]
        return queue[0].copy(), None

    def _hold(self, target: tuple[np.ndarray, np.ndarray], mode: str) -> None:
        """Steer to a recovery / escape goal for up to ``recovery_every`` steps."""
        st = self.state
        st.local_goal, st.path = target
        st.mode, st.mode_until = mode, st.step + self.config.recovery_every


def goal_from_observation(pose: np.ndarray, pointgoal: np.ndarray) -> np.ndarray:
    """Goal (x, y) in the start frame from the pose (x, y, yaw) and (rho, phi) relative to
    the agent (phi CCW from the heading)."""
    return se2.from_polar(pose, float(pointgoal[0]), float(pointgoal[1]))


__all__ = ["POSE_ESTIMATORS", "Navigator", "NavigatorConfig", "NavigatorState",
           "collision_patch_cells", "goal_from_observation", "mark_collision_patch",
           "navigator_config"]
