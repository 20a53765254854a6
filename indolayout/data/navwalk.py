"""Navigation-time frames: a walk through one house that looks like PointNav episodes, so
that the dataset holds the views a navigating agent sees (issue: the coverage exploration of
:mod:`indolayout.data.explore` keeps away from walls, and the thesis' filters drop the
frames where an obstacle fills the view, which are the frames that decide a collision).

The walk is a chain of PointNav-like episodes in one house. Each episode starts where the
last one ended, with a goal drawn on the same island at a geodesic of ``goal_distance`` m
(uniform), and the env is reset with it (so the step counter and truncation are the
episode's). The agent acts with the shortest-path follower (:mod:`pointnav_env.follower`),
perturbed as a learned-mapper agent is:

- **random detours**: with probability ``random_action_prob`` a uniformly random move
  (forward or a turn) replaces the follower's action;
- **spins in place**: with probability ``spin_prob`` per step, 6-36 turns in one direction
  (the navigator's initial turns, its recoveries and its boxed-in rotations);
- **wall runs**: with probability ``wall_run_prob`` per step the agent walks straight until
  a forward step collides (at most ``wall_run_steps`` steps), then stays ``wall_dwell``
  steps at the obstacle, alternating small turns and forward attempts that collide again,
  as a stuck agent does: frames right in front of walls and furniture, with collisions.

An episode ends when the follower would STOP (the goal is reached) or after
``episode_steps`` steps; the next one then starts from the agent's pose. Only the env's
actions are used (1 forward 0.25 m, 2 / 3 turn 10 deg); STOP never reaches the env.
Deterministic for a given Generator.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from indolayout.data.explore import ExploreStep
from pointnav_env.conventions import difficulty_of
from pointnav_env.env import MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, IndoPointNavEnv
from pointnav_env.episodes import PointNavEpisode
from pointnav_env.follower import ShortestPathFollower
from pointnav_env.measures import STOP

MOVES = (MOVE_FORWARD, TURN_LEFT, TURN_RIGHT)


@dataclass(frozen=True)
class NavWalkConfig:
    """Rules of the navigation walk (metres; probabilities per step)."""

    max_steps: int = 3000  # step budget of the whole walk (actions)
    episode_steps: int = 250  # an episode that has not reached its goal ends here
    goal_distance: tuple[float, float] = (1.0, 12.0)  # m of geodesic, uniform
    random_action_prob: float = 0.15
    spin_prob: float = 0.03
    spin_turns: tuple[int, int] = (6, 36)  # inclusive range of turns in one spin
    wall_run_prob: float = 0.04
    wall_run_steps: int = 25  # forward steps of a wall run before it gives up
    wall_dwell: int = 6  # steps spent at the obstacle after a wall run collides

    def __post_init__(self) -> None:
        probs = (self.random_action_prob, self.spin_prob, self.wall_run_prob)
        if not all(0.0 <= p <= 1.0 for p in probs):
            raise ValueError(f"probabilities must be in [0, 1], got {probs}")
        lo, hi = self.goal_distance
        if not 0.0 < lo <= hi:
            raise ValueError(f"goal_distance must be 0 < low <= high m, got {self.goal_distance}")
        if self.max_steps < 1 or self.episode_steps < 1 or self.spin_turns[0] < 1 \
                or self.spin_turns[0] > self.spin_turns[1]:
            raise ValueError("max_steps >= 1, episode_steps >= 1 and 1 <= spin_turns[0] <= "
                             f"spin_turns[1] required, got {self.max_steps}, "
                             f"{self.episode_steps}, {self.spin_turns}")


@dataclass
class NavigationWalker:
    """Walks the env's scene as described in the module docstring.

    ``env``: an :class:`IndoPointNavEnv` (e.g. from
    :func:`indolayout.data.explore.make_house_env`); ``rng`` drives the start, the goals and
    every perturbation."""

    env: IndoPointNavEnv
    scene_id: str
    rng: np.random.Generator
    config: NavWalkConfig = field(default_factory=NavWalkConfig)
    actions: list[int] = field(default_factory=list, init=False)
    collisions: int = field(default=0, init=False)
    episodes: int = field(default=0, init=False)

    def _setup(self) -> None:
        self.nav = self.env.sim.load_scene(self.scene_id).navmap
        self.region = self.nav.islands == 1
        if not self.region.any():
            raise ValueError(f"scene {self.scene_id!r} has no navigable area")
        self.follower = ShortestPathFollower(self.env)

    def _new_episode(self, start: np.ndarray, yaw: float) -> dict[str, np.ndarray] | None:
        """Reset the env with a goal drawn for ``start``; None when no cell of the island is
        at a usable geodesic (a one-cell island)."""
        nav, (lo, hi) = self.nav, self.config.goal_distance
        field_ = nav.distance_field(start)
        ok = self.region & np.isfinite(field_) & (field_ >= 0.5)
        if not ok.any():
            return None
        want = float(self.rng.uniform(lo, hi))
        cells = np.argwhere(ok)
        d = field_[ok]
        # the cells nearest the wanted geodesic; one of the closest 32 at random
        near = np.argsort(np.abs(d - want))[:32]
        rc = cells[int(near[int(self.rng.integers(len(near)))])]
        goal = nav.grid.cell_to_world(rc)
        geo = max(float(nav.geodesic_distance(start, goal)), 1e-3)
        z = nav.topdown.floor_z
        self.episodes += 1
        ep = PointNavEpisode(f"walk_{self.episodes}", self.scene_id, (start[0], start[1], z),
                             yaw, (goal[0], goal[1], z), geo, difficulty_of(geo))
        obs, _ = self.env.reset(options={"episode": ep})
        return obs

    def _continue_here(self) -> bool:
        """Start the next episode from the agent's pose; False when no goal is left."""
        a = self.env.sim.agent
        return self._new_episode(a.xy.copy(), a.yaw) is not None

    def _record(self, step: int, action: int | None, obs, collided: bool) -> ExploreStep:
        a = self.env.sim.agent
        return ExploreStep(step, action, obs, a.x, a.y, a.yaw, 0.0, collided)

    def _dwell(self) -> list[int]:
        """The actions after a wall run collided (consumed from the end): alternating turn /
        forward at the obstacle, turning one way."""
        c = self.config
        turn = TURN_LEFT if self.rng.random() < 0.5 else TURN_RIGHT
        dwell = [turn if i % 2 == 0 else MOVE_FORWARD for i in range(c.wall_dwell)]
        return dwell[::-1]

    def run(self) -> Iterator[ExploreStep]:
        """Yields the first reset observation (step 0) and one :class:`ExploreStep` per action
        until ``max_steps``; ``ExploreStep.coverage`` is 0 (the walk does not measure it)."""
        self._setup()
        c = self.config
        self.actions, self.collisions, self.episodes = [], 0, 0
        start = self.nav.sample_navigable_point(self.rng, island=1)
        obs = self._new_episode(np.asarray(start[:2], float),
                                float(self.rng.uniform(-math.pi, math.pi)))
        if obs is None:
            raise ValueError(f"scene {self.scene_id!r}: no goal is reachable on its main island")
        yield self._record(0, None, obs, False)
        queue: list[int] = []  # scripted actions (spins, dwell), consumed from the end
        run_left = 0  # forward steps left in a wall run
        in_episode = 0
        for step in range(1, c.max_steps + 1):
            if run_left > 0:
                action = MOVE_FORWARD
            elif queue:
                action = queue.pop()
            else:
                action = self.follower.act()
                if action == STOP or in_episode >= c.episode_steps:
                    if not self._continue_here():
                        return
                    in_episode = 0
                    action = self.follower.act()
                    if action == STOP:  # the new goal is under the agent: turn instead
                        action = TURN_LEFT
                u = self.rng.random()
                if u < c.wall_run_prob:
                    run_left, action = c.wall_run_steps, MOVE_FORWARD
                elif u < c.wall_run_prob + c.spin_prob:
                    n = int(self.rng.integers(c.spin_turns[0], c.spin_turns[1] + 1))
                    turn = TURN_LEFT if self.rng.random() < 0.5 else TURN_RIGHT
                    queue = [turn] * (n - 1)
                    action = turn
                elif u < c.wall_run_prob + c.spin_prob + c.random_action_prob:
                    action = MOVES[int(self.rng.integers(len(MOVES)))]
            self.actions.append(action)
            obs, _, terminated, truncated, info = self.env.step(action)
            collided = bool(info.get("collided", False))
            self.collisions += collided
            in_episode += 1
            if run_left > 0:
                run_left -= 1
                if collided:
                    run_left, queue = 0, self._dwell()
            yield self._record(step, action, obs, collided)
            if terminated or truncated:  # cannot happen without STOP; be safe anyway
                if not self._continue_here():
                    return
                in_episode = 0
