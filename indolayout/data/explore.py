"""Coverage exploration of one house (thesis ch. 5): the agent walks the whole
navigable area with the env's own actions while the dataset records what it sees.

Coverage
    A boolean mask on the navmap grid (5 cm). After every step the cells **seen** are marked
    covered: navigable cells of the explored island within ``view_range`` (1.5 m) of the agent
    inside its ``view_fov_deg`` (90 deg) camera cone, found by casting rays that stop at
    view-blocking geometry (walls, tall furniture: ``topdown.view_blocking``). So a room
    behind a wall is not covered by standing next to the wall, and turning in place covers
    all directions. Coverage = covered / navigable cells of the island the agent starts on
    (the largest one).

Goals
    The next goal is a navigable, not-yet-covered cell of that island, preferring nearby ones
    (geodesic distance from one distance field computed at the agent, plus ``turn_cost`` per
    radian off the current heading, so the agent does not keep turning round) and keeping away from
    walls (``navmap.clearance >= min_clearance``, relaxed when no such cell is left). A small
    random jitter from the Generator breaks ties, so runs differ by seed but are deterministic.
    A goal is dropped once it is covered (seen on the way), reached, or when no progress was
    made toward it for ``stuck_steps`` steps (then it is blacklisted).

Motion
    Only the env's actions (1 forward 0.25 m, 2 / 3 turn 10 deg; 0 STOP is never used).
    Toward a goal, the follower's greedy look-ahead on the goal's distance field
    (:mod:`pointnav_env.follower`): over every heading reachable by turning, simulate one
    forward step and turn toward the one that ends geodesically closest. At the start and at
    each reached goal the agent turns ``spin_turns`` times in place (36 x 10 deg = 360 deg).

Scenes with their own HouseParams
    The env only takes scene ids and builds ``house/<seed>`` with default HouseParams. Dataset
    splits need their own params (sizes, held-out furniture library, shifted materials), so
    :func:`make_house_env` builds the Scene itself and hands it to the env's simulator with
    ``env.sim.add_scene`` (which computes its maps with
    :func:`pointnav_env.scene_sets.bundle_from_scene`). Writing the house to a .glb instead
    would lose its semantics and textures. The cache holds up to 4 scenes and the env is
    given only this one, so the entry is never evicted.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from pointnav_env.conventions import (difficulty_of)
from pointnav_env.env import MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, IndoPointNavEnv
from pointnav_env.episodes import PointNavEpisode
from pointnav_env.scenes.scene import Scene

VALID_ACTIONS = (MOVE_FORWARD, TURN_LEFT, TURN_RIGHT)
DATASET_SENSORS = ("rgb", "depth", "pose", "local_map", "visible_map")
MIN_PROGRESS = 0.01  # m of geodesic a forward step must gain (as in the follower)


def make_house_env(scene_id: str, scene: Scene, *, image_size: int | tuple[int, int] = 128,
                   sensors: tuple[str, ...] = DATASET_SENSORS, catalog="none",
                   **env_kwargs) -> IndoPointNavEnv:
    """An :class:`IndoPointNavEnv` on ``scene`` (built with any HouseParams) under the id
    ``scene_id``, by pre-populating its scene cache (see the module docstring)."""
    env = IndoPointNavEnv(scenes=[scene_id], sensors=sensors, image_size=image_size,
                          catalog=catalog, **env_kwargs)
    env.sim.add_scene(scene_id, scene)
    return env


@dataclass(frozen=True)
class ExploreConfig:
    """Rules of the coverage exploration (metres, degrees at this edge)."""

    coverage_target: float = 0.95  # stop at this fraction of the island covered
    max_steps: int = 3000  # step budget (actions)
    view_range: float = 1.5  # m: cells this close in the view cone get covered
    view_fov_deg: float = 90.0
    min_clearance: float = 0.3  # m: goals keep this far from obstacles when possible
    goal_reached: float = 0.25  # m geodesic: the goal counts as reached
    spin_turns: int = 36  # turns in place at the start and at each reached goal
    stuck_steps: int = 24  # steps without progress before a goal is blacklisted
    goal_jitter: float = 0.3  # m: uniform noise added to goal scores (tie-breaks)
    turn_cost: float = 0.5  # m per radian between the heading and the goal's bearing

    def __post_init__(self) -> None:
        if not 0.0 < self.coverage_target <= 1.0:
            raise ValueError(f"coverage_target must be in (0, 1], got {self.coverage_target}")
        if self.max_steps < 1 or self.view_range <= 0 or not 0 < self.view_fov_deg <= 360:
            raise ValueError("max_steps >= 1, view_range > 0 and view_fov_deg in (0, 360] "
                             f"required, got {self.max_steps}, {self.view_range}, "
                             f"{self.view_fov_deg}")


@dataclass
class ExploreStep:
    """One step of the exploration: the observation after ``action`` (``None`` for the
    reset), the world pose (x, y m; yaw rad CCW from +X), the coverage so far and whether
    the action's forward step collided."""

    step: int
    action: int | None
    obs: dict[str, np.ndarray]
    x: float
    y: float
    yaw: float
    coverage: float
    collided: bool = False


@dataclass
class _Goal:
    xy: np.ndarray
    cell: tuple[int, int]
    best: float = math.inf
    since_progress: int = 0


@dataclass
class CoverageExplorer:
    """Explores the env's current scene to cover it; see the module docstring.

    ``env``: an :class:`IndoPointNavEnv` (e.g. from :func:`make_house_env`) whose
    ``scene_id`` is loaded by :meth:`run`; ``rng`` drives the start pose and goal choice."""

    env: IndoPointNavEnv
    scene_id: str
    rng: np.random.Generator
    config: ExploreConfig = field(default_factory=ExploreConfig)
    actions: list[int] = field(default_factory=list, init=False)

    # --- coverage ---------------------------------------------------------------------
    def _setup(self) -> None:
        nav = self.env.sim.load_scene(self.scene_id).navmap
        self.nav = nav
        self.island = 1
        self.region = nav.islands == self.island
        if not self.region.any():
            raise ValueError(f"scene {self.scene_id!r} has no navigable area")
        self.covered = np.zeros(nav.grid.shape, bool)
        self.blacklist = np.zeros(nav.grid.shape, bool)
        self.total = int(self.region.sum())
        c = self.config
        n_rays = max(3, int(math.ceil(math.radians(c.view_fov_deg) * c.view_range
                                      / (0.5 * nav.grid.resolution))) + 1)
        self._ray_angles = np.linspace(-0.5, 0.5, n_rays) * math.radians(c.view_fov_deg)
        self._ray_dists = np.arange(0.5, c.view_range / (0.5 * nav.grid.resolution) + 1
                                    ) * 0.5 * nav.grid.resolution

    @property
    def coverage(self) -> float:
        return float((self.covered & self.region).sum()) / self.total

    def _mark_seen(self) -> None:
        a, g = self.env.sim.agent, self.nav.grid
        ang = a.yaw + self._ray_angles[:, None]
        pts = np.stack([a.x + np.cos(ang) * self._ray_dists, a.y + np.sin(ang) * self._ray_dists],
                       axis=-1)
        rc = g.world_to_cell(pts)
        inside = g.contains(rc)
        r, cc = np.clip(rc[..., 0], 0, g.shape[0] - 1), np.clip(rc[..., 1], 0, g.shape[1] - 1)
        blocked = self.nav.topdown.view_blocking[r, cc] | ~inside
        open_ = np.cumprod(~blocked, axis=1).astype(bool)  # stops at the first blocking cell
        self.covered[r[open_], cc[open_]] = True
        here = g.world_to_cell(a.xy)
        self.covered[tuple(here)] = True

    # --- goals ------------------------------------------------------------------------
    def _choose_goal(self) -> _Goal | None:
        nav, c = self.nav, self.config
        field_ = nav.distance_field(self.env.sim.agent.xy)
        open_ = self.region & ~self.covered & ~self.blacklist & np.isfinite(field_)
        cand = open_ & (nav.clearance >= c.min_clearance)
        if not cand.any():
            cand = open_
        if not cand.any():
            return None
        cells = np.argwhere(cand)
        a = self.env.sim.agent
        xy = nav.grid.cell_to_world(cells)
        bearing = np.arctan2(xy[:, 1] - a.y, xy[:, 0] - a.x) - a.yaw
        off = np.abs(np.arctan2(np.sin(bearing), np.cos(bearing)))
        score = (field_[cand] + c.turn_cost * off
                 + self.rng.uniform(0.0, c.goal_jitter, len(cells)))
        rc = cells[int(np.argmin(score))]
        return _Goal(nav.grid.cell_to_world(rc), (int(rc[0]), int(rc[1])))

    def _drop(self, goal: _Goal) -> None:
        """Blacklist the cells around an unreachable goal (0.25 m)."""
        r, c = goal.cell
        k = max(1, int(round(0.25 / self.nav.grid.resolution)))
        self.blacklist[max(0, r - k):r + k + 1, max(0, c - k):c + k + 1] = True

    def _toward(self, goal: _Goal, here: float) -> int:
        """The follower's look-ahead: first action toward the best one-step heading."""
        sim, nav = self.env.sim, self.nav
        field_ = nav.distance_field(goal.xy)
        a = sim.agent
        turn = math.radians(self.env.config.turn_angle_deg)
        n = int(math.ceil(math.pi / turn))
        ks = sorted(range(-n, n + 1), key=abs)
        ends = [nav._sample(field_, sim.forward_result(a.x, a.y, a.yaw + k * turn)[:2])
                for k in ks]
        best = min(ends)
        if best > here - MIN_PROGRESS:  # nothing helps: turn toward the goal
            heading = math.atan2(goal.xy[1] - a.y, goal.xy[0] - a.x)
            return TURN_LEFT if math.sin(heading - a.yaw) >= 0 else TURN_RIGHT
        k = next(k for k, d in zip(ks, ends) if d <= best + 0.02)
        if k == 0:
            return MOVE_FORWARD
        return TURN_LEFT if k > 0 else TURN_RIGHT

    # --- the loop ---------------------------------------------------------------------
    def _start_episode(self) -> dict[str, np.ndarray]:
        nav = self.nav
        good = self.region & (nav.clearance >= self.config.min_clearance)
        mask = good if good.any() else self.region
        cells = np.argwhere(mask)
        start = nav.grid.cell_to_world(cells[int(self.rng.integers(len(cells)))])
        yaw = float(self.rng.uniform(-math.pi, math.pi))
        # the env needs a reachable goal; the exploration never uses it (no STOP)
        field_ = nav.distance_field(start)
        far = np.where(self.region & np.isfinite(field_), field_, -1.0)
        gc = np.unravel_index(int(np.argmax(far)), far.shape)
        goal = nav.grid.cell_to_world(np.array(gc))
        geo = max(float(nav.geodesic_distance(start, goal)), 1e-3)
        ep = PointNavEpisode("explore", self.scene_id, (start[0], start[1], nav.topdown.floor_z),
                             yaw, (goal[0], goal[1], nav.topdown.floor_z), geo,
                             difficulty_of(geo))
        obs, _ = self.env.reset(options={"episode": ep})
        return obs

    def _record(self, step: int, action: int | None, obs) -> ExploreStep:
        a = self.env.sim.agent
        return ExploreStep(step, action, obs, a.x, a.y, a.yaw, self.coverage)

    def run(self) -> Iterator[ExploreStep]:
        """Yields the reset observation (step 0) and one :class:`ExploreStep` per action until
        the coverage target, the step budget, or no reachable uncovered cell is left."""
        self._setup()
        c = self.config
        self.actions = []
        obs = self._start_episode()
        self._mark_seen()
        yield self._record(0, None, obs)
        queue = [TURN_LEFT] * c.spin_turns
        goal: _Goal | None = None
        for step in range(1, c.max_steps + 1):
            if self.coverage >= c.coverage_target:
                return
            if not queue:
                action = None
                while action is None:
                    if goal is not None and self.covered[goal.cell]:
                        goal = None
                    if goal is None:
                        goal = self._choose_goal()
                        if goal is None:
                            return
                    here = self.nav._sample(self.nav.distance_field(goal.xy),
                                            self.env.sim.agent.xy)
                    if here <= c.goal_reached:
                        self.covered[goal.cell] = True
                        goal = None
                        queue = [TURN_LEFT] * c.spin_turns
                        if queue:
                            action = queue.pop()
                        continue
                    if here < goal.best - MIN_PROGRESS:
                        goal.best, goal.since_progress = here, 0
                    else:
                        goal.since_progress += 1
                    if goal.since_progress > c.stuck_steps:
                        self._drop(goal)
                        goal = None
                        continue
                    action = self._toward(goal, here)
            else:
                action = queue.pop()
            assert action in VALID_ACTIONS
            self.actions.append(action)
            obs, *_ = self.env.step(action)
            self._mark_seen()
            yield self._record(step, action, obs)
