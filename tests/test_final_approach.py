"""The final approach (agents.final_approach): exact actions end within its tolerance of any
goal within 0.5 m, it stays off outside its radius, and it never plans through blocked cells."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pointnav_env  # noqa: F401  (registers the env)

from agents.final_approach import MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, ApproachConfig, approach_action
from agents.mappers import OracleMapper
from agents.navigator import Navigator, NavigatorConfig
from pointnav_env.conventions import GridSpec, difficulty_of
from pointnav_env.env import IndoPointNavEnv
from pointnav_env.episodes import PointNavEpisode
from pointnav_env.measures import STOP

ON = ApproachConfig(radius=0.5, max_steps=60)


def _apply(pose: np.ndarray, action: int) -> np.ndarray:
    """The noise-free motion model: 0.25 m forward, 10 deg turns (CCW = left)."""
    x, y, t = pose
    if action == MOVE_FORWARD:
        return np.array([x + 0.25 * math.cos(t), y + 0.25 * math.sin(t), t])
    return np.array([x, y, t + math.radians(10 if action == TURN_LEFT else -10)])


def _run(pose, goal, config=ON, blocked_window=None, limit=80):
    actions = []
    for _ in range(limit):
        a = approach_action(pose, goal, config, blocked_window)
        actions.append(a)
        if a is None or a == STOP:
            break
        pose = _apply(pose, a)
    return pose, actions


def test_exact_actions_end_within_tolerance_of_any_goal_in_reach():
    rng = np.random.default_rng(3)
    finals, forwards = [], []
    for _ in range(200):
        pose = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-math.pi, math.pi)])
        r, phi = rng.uniform(0.06, 0.49), rng.uniform(-math.pi, math.pi)
        goal = pose[:2] + r * np.array([math.cos(phi), math.sin(phi)])
        end, actions = _run(pose, goal)
        assert actions[-1] == STOP
        finals.append(np.hypot(*(goal - end[:2])))
        forwards.append(actions.count(MOVE_FORWARD))
    assert max(finals) < ON.tolerance + 1e-9
    assert max(forwards) <= 3   # two-move plans, re-searched each step


def test_goal_straight_ahead_is_one_step():
    pose = np.array([0.0, 0.0, 0.0])
    assert approach_action(pose, np.array([0.25, 0.0]), ON) == MOVE_FORWARD
    assert approach_action(_apply(pose, MOVE_FORWARD), np.array([0.25, 0.0]), ON) == STOP


def test_turns_the_short_way():
    pose = np.array([0.0, 0.0, 0.0])
    assert approach_action(pose, np.array([0.0, 0.25]), ON) == TURN_LEFT     # 90 deg left
    assert approach_action(pose, np.array([0.0, -0.25]), ON) == TURN_RIGHT


def test_off_outside_the_radius_and_by_default():
    pose = np.array([0.0, 0.0, 0.0])
    assert approach_action(pose, np.array([0.6, 0.0]), ON) is None
    assert approach_action(pose, np.array([0.2, 0.0]), ApproachConfig()) is None  # radius 0
    assert approach_action(pose, np.array([0.03, 0.0]), ON) == STOP               # tolerance


def _blocked_beyond(x_block: float):
    """A map whose cells with x >= ``x_block`` are blocked, 0.05 m cells around the origin."""
    def window(xy, half):
        grid = GridSpec(x_min=-2.0, y_max=2.0, resolution=0.05, shape=(80, 80))
        cols = np.arange(80) * 0.05 - 2.0 + 0.025
        return np.broadcast_to(cols[None, :] >= x_block, (80, 80)).copy(), grid
    return window


def test_never_steps_onto_blocked_cells():
    wall = _blocked_beyond(0.1)
    for goal in (np.array([0.3, 0.0]), np.array([0.35, -0.2])):   # behind the wall at x = 0.1
        pose, xs = np.array([0.0, 0.0, 0.0]), []
        for _ in range(80):
            a = approach_action(pose, goal, ON, wall)
            if a == STOP:
                break
            pose = _apply(pose, a)
            xs.append(pose[0])
        assert a == STOP
        assert max(xs, default=0.0) < 0.1          # up to the wall, not through it
        assert np.hypot(*(goal - pose[:2])) > 0.19  # so no closer than the wall allows
    # a goal on the free side is still reached
    goal = np.array([-0.3, 0.2])
    end, actions = _run(np.array([0.0, 0.0, 0.0]), goal, blocked_window=wall)
    assert actions[-1] == STOP and np.hypot(*(goal - end[:2])) < ON.tolerance


@pytest.fixture(scope="module")
def walled_room_episode(walled_room_path):
    """An env on the walled room of ``conftest.walled_room_path`` and an open-room episode."""
    env = IndoPointNavEnv(scenes=[str(walled_room_path)],
                          sensors=("local_map", "pointgoal_with_gps_compass", "pose"))
    sid = env._source.scene_ids[0]
    start, goal = (2.0, 2.0), (3.5, 5.0)   # the plain stop rule ends 0.12 m away here
    g = env.sim.load_scene(sid).navmap.geodesic_distance(start, goal)
    yield env, PointNavEpisode("t", sid, (*start, 0.0), 0.3, (*goal, 0.0), g, difficulty_of(g))
    env.close()


def _distance_at_stop(env, episode, approach: ApproachConfig) -> tuple[float, int]:
    nav = Navigator(OracleMapper(), NavigatorConfig(approach=approach))
    obs, info = env.reset(options={"episode": episode})
    nav.reset()
    for _ in range(500):
        obs, _, done, _, info = env.step(nav.act(obs))
        if done:
            break
    assert info["success"] == 1.0
    return float(info["distance_to_goal"]), nav.state.approach_steps


def test_navigator_stops_closer_with_the_approach(walled_room_episode):
    plain, plain_steps = _distance_at_stop(*walled_room_episode, ApproachConfig())
    near, near_steps = _distance_at_stop(*walled_room_episode, ApproachConfig(radius=0.5))
    assert plain_steps == 0 and near_steps > 0
    assert near < ON.tolerance + 0.03   # the success check's geodesic reads up to ~2 cm more
    assert near < plain - 0.05
