"""IndoPointNav-v0: Gymnasium conventions, measures on hand-built trajectories, bad input."""

from __future__ import annotations

import functools
import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
import trimesh

import pointnav_env  # noqa: F401  (registers the env)
from pointnav_env.env import MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, IndoPointNavEnv
from pointnav_env.episodes import PointNavEpisode, save_episodes
from pointnav_env.follower import ShortestPathFollower
from pointnav_env.measures import STOP

FAST = dict(split="val", num_scenes=2, catalog="none")


@pytest.fixture(scope="module")
def open_room(tmp_path_factory):
    """A 10 m x 10 m floor with a 20 cm wall from (6, 0) to (6, 7): files the env loads."""
    floor = trimesh.creation.box(extents=[10, 10, 0.1])
    floor.apply_translation([5, 5, -0.05])
    wall = trimesh.creation.box(extents=[0.2, 7.0, 2.5])
    wall.apply_translation([6, 3.5, 1.25])
    path = tmp_path_factory.mktemp("scenes") / "open_room.glb"
    trimesh.Scene([floor, wall]).export(path)
    return str(path)


def _episode(env, start, yaw, goal, eid="hand"):
    nav = env.unwrapped.sim.load_scene(env.unwrapped._source.scene_ids[0]).navmap
    g = nav.geodesic_distance(start, goal)
    from pointnav_env.conventions import difficulty_of
    return PointNavEpisode(eid, env.unwrapped._source.scene_ids[0], (*start, 0.0), yaw,
                           (*goal, 0.0), g, difficulty_of(g))


def _run(env, episode, actions):
    env.reset(seed=0, options={"episode": episode})
    info = None
    for a in actions:
        _, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    return info


@pytest.fixture(scope="module")
def room_env(open_room):
    env = IndoPointNavEnv(scenes=[open_room], sensors=("pointgoal_with_gps_compass", "pose"))
    yield env
    env.close()


def test_straight_path_success_spl_one(room_env):
    ep = _episode(room_env, (2.0, 3.0), 0.0, (4.0, 3.0))
    assert ep.geodesic_distance == pytest.approx(2.0, abs=0.02)
    info = _run(room_env, ep, [MOVE_FORWARD] * 8 + [STOP])
    assert info["success"] == 1.0
    assert info["path_length"] == pytest.approx(2.0, abs=1e-9)
    L = ep.geodesic_distance
    assert info["spl"] == pytest.approx(L / max(L, 2.0), abs=1e-9)
    assert info["time"] == 9 and info["collisions"] == 0
    assert info["distance_to_goal"] < 0.05


def test_detour_halves_spl(room_env):
    ep = _episode(room_env, (2.0, 3.0), 0.0, (4.0, 3.0))
    turn_back = [TURN_LEFT] * 18  # 180 deg
    actions = [*turn_back, *[MOVE_FORWARD] * 4, *turn_back, *[MOVE_FORWARD] * 12, STOP]
    info = _run(room_env, ep, actions)
    assert info["success"] == 1.0
    assert info["path_length"] == pytest.approx(4.0, abs=1e-6)
    L = ep.geodesic_distance
    assert info["spl"] == pytest.approx(L / max(L, 4.0), abs=1e-6)
    assert info["time"] == len(actions)


def test_stop_early_fails_with_soft_spl(room_env):
    ep = _episode(room_env, (2.0, 3.0), 0.0, (4.0, 3.0))
    info = _run(room_env, ep, [MOVE_FORWARD] * 4 + [STOP])
    assert info["success"] == 0.0 and info["spl"] == 0.0
    d0, dT = ep.geodesic_distance, info["distance_to_goal"]
    assert info["soft_spl"] == pytest.approx((1 - dT / d0) * d0 / max(d0, 1.0), abs=1e-6)
    assert info["soft_spl"] == pytest.approx(0.5, abs=0.02)


def test_never_stopping_is_truncated_at_500_without_success(open_room):
    env = gym.make("IndoPointNav-v0", scenes=[open_room], sensors=("pose",))
    env.reset(seed=1)
    steps = 0
    for steps in range(1, 501):  # noqa: B007 - the step count is read after the loop
        _, _, term, trunc, info = env.step(TURN_LEFT)
        assert not term
        if trunc:
            break
    assert steps == 500 and trunc and info["time"] == 500 and info["success"] == 0.0
    env.close()


def test_collision_stops_at_the_wall(room_env):
    ep = _episode(room_env, (5.0, 3.0), 0.0, (7.0, 8.0))
    info = _run(room_env, ep, [MOVE_FORWARD] * 6)
    assert info["collisions"] >= 1 and info["collided"]
    x = room_env.sim.agent.x
    assert 5.6 < x < 5.9  # the wall's face is at 5.9; the agent's radius keeps it off
    assert info["path_length"] == pytest.approx(x - 5.0, abs=1e-6)


def test_reward_is_progress_minus_step_plus_success(room_env):
    ep = _episode(room_env, (2.0, 3.0), 0.0, (4.0, 3.0))
    room_env.reset(seed=0, options={"episode": ep})
    _, r, *_ = room_env.step(MOVE_FORWARD)
    assert r == pytest.approx(0.25 - 0.01, abs=0.01)
    _, r, *_ = room_env.step(TURN_RIGHT)
    assert r == pytest.approx(-0.01, abs=1e-6)
    for _ in range(1):
        room_env.step(TURN_LEFT)
    for _ in range(7):
        room_env.step(MOVE_FORWARD)
    _, r, term, _, info = room_env.step(STOP)
    assert term and info["success"] == 1.0 and r == pytest.approx(2.5 - 0.01, abs=0.01)


def test_pose_and_pointgoal_stay_consistent(open_room):
    env = IndoPointNavEnv(scenes=[open_room], sensors=("pointgoal_with_gps_compass", "pose"))
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    goals = []
    for _ in range(60):
        x, y, yaw = obs["pose"]
        rho, phi = obs["pointgoal_with_gps_compass"]
        goals.append([x + rho * math.cos(yaw + phi), y + rho * math.sin(yaw + phi)])
        obs, _, term, _, _ = env.step(int(rng.integers(1, 4)))
    goals = np.array(goals)
    assert np.abs(goals - goals[0]).max() < 1e-3  # the goal in the start frame never moves
    env.close()


def test_gymnasium_and_sb3_env_checkers():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = IndoPointNavEnv(**FAST, sensors=("rgb", "depth", "pointgoal_with_gps_compass", "pose"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # expected: SB3 advises uint8 for image-shaped observations; depth is float metres
        warnings.filterwarnings("ignore", message=".*observation (space )?depth is an image.*")
        check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)
    env.close()


def test_same_seed_same_rollout():
    def rollout():
        env = gym.make("IndoPointNav-v0", **FAST, sensors=("rgb", "pointgoal_with_gps_compass"))
        obs, info = env.reset(seed=7)
        out = [(obs["rgb"].copy(), obs["pointgoal_with_gps_compass"].copy(), info["episode_id"])]
        rng = np.random.default_rng(1)
        for _ in range(50):
            obs, r, term, trunc, info = env.step(int(rng.integers(1, 4)))
            out.append((obs["rgb"].copy(), obs["pointgoal_with_gps_compass"].copy(), r))
        env.close()
        return out

    a, b = rollout(), rollout()
    for (ra, pa, xa), (rb, pb, xb) in zip(a, b, strict=False):
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(pa, pb)
        assert xa == xb


def test_pickle_round_trip_gives_the_same_next_observation():
    env = IndoPointNavEnv(**FAST, sensors=("rgb", "pointgoal_with_gps_compass", "pose"))
    env.reset(seed=2)
    for a in (MOVE_FORWARD, TURN_LEFT, MOVE_FORWARD):
        env.step(a)
    clone = pickle.loads(pickle.dumps(env))
    o1, r1, *_ = env.step(MOVE_FORWARD)
    o2, r2, *_ = clone.step(MOVE_FORWARD)
    for k in o1:
        np.testing.assert_array_equal(o1[k], o2[k])
    assert r1 == r2
    env.close()
    clone.close()


def test_observation_shapes_and_render():
    env = IndoPointNavEnv(**FAST, image_size=(96, 128), render_mode="rgb_array",
                          sensors=("rgb", "depth", "pointgoal_with_gps_compass", "pose",
                                   "local_map", "visible_map"))
    obs, info = env.reset(seed=0)
    assert obs["rgb"].shape == (96, 128, 3) and obs["depth"].shape == (96, 128, 1)
    assert obs["local_map"].shape == (128, 128) and obs["visible_map"].shape == (128, 128)
    assert set(np.unique(obs["local_map"])) <= {0, 1, 2} and (obs["local_map"] == 2).any()
    assert env.observation_space.contains(obs)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[0] >= 256 and frame.dtype == np.uint8
    for key in ("distance_to_goal", "success", "spl", "soft_spl", "path_length", "time",
                "collisions", "difficulty", "collided"):
        assert key in info
    env.close()
    env.close()  # idempotent


@pytest.mark.slow
def test_vector_envs():
    # picklable env_fns and 'spawn': this test process has already started OpenGL, and Mesa
    # cannot start it again in a forked child (render.FORK_HELP)
    fns = [functools.partial(gym.make, "pointnav_env:IndoPointNav-v0", **FAST,
                             sensors=("rgb", "pointgoal_with_gps_compass")) for _ in range(2)]
    for venv in (gym.vector.SyncVectorEnv(fns), gym.vector.AsyncVectorEnv(fns, context="spawn")):
        obs, _ = venv.reset(seed=[0, 1])
        assert obs["rgb"].shape == (2, 128, 128, 3)
        for _ in range(3):
            obs, r, term, trunc, info = venv.step(np.array([1, 2]))
        assert r.shape == (2,)
        venv.close()


@pytest.mark.slow
def test_follower_solves_val_episodes():
    env = IndoPointNavEnv(split="val", num_scenes=4, catalog="none", balanced=True,
                          episodes_per_scene=4, sensors=("pointgoal_with_gps_compass",))
    follower = ShortestPathFollower(env)
    results = []
    for k in range(51):
        env.reset(seed=k if k == 0 else None)
        for _ in range(500):
            _, _, term, _, info = env.step(follower.act())
            if term:
                break
        results.append((info["success"], info["spl"], info["difficulty"]))
    success = np.mean([r[0] for r in results])
    spl = np.mean([r[1] for r in results])
    assert success >= 0.98, results
    assert spl >= 0.9
    assert {r[2] for r in results} == {"easy", "medium", "hard"}
    env.close()


def test_bad_input_errors(open_room, room_env):
    with pytest.raises(ValueError, match="valid splits"):
        IndoPointNavEnv(split="nope")
    with pytest.raises(ValueError, match="valid sensors"):
        IndoPointNavEnv(scenes=[open_room], sensors=("rgb", "lidar"))
    with pytest.raises(FileNotFoundError, match="does not exist"):
        IndoPointNavEnv(scenes=["/no/such/scene.glb"])
    room_env.reset(seed=0)
    with pytest.raises(ValueError, match="valid actions: 0 STOP"):
        room_env.step(7)
    ep = _episode(room_env, (2.0, 3.0), 0.0, (4.0, 3.0))
    bad = PointNavEpisode("walled-in", ep.scene_id, (2.0, 3.0, 0.0), 0.0, (6.0, 3.0, 0.0), 4.0,
                          "easy")  # the goal lies inside the wall
    with pytest.raises(ValueError, match="walled-in"):
        room_env.reset(options={"episode": bad})


def test_episode_file_drives_the_env(tmp_path, room_env, open_room):
    eps = [_episode(room_env, (2.0, 3.0), 0.0, (4.0, 3.0), "a"),
           _episode(room_env, (2.0, 5.0), 1.0, (8.0, 8.0), "b")]
    path = tmp_path / "eps.json.gz"
    save_episodes(path, eps)
    env = IndoPointNavEnv(episodes=path, sensors=("pose",))
    ids = [env.reset(seed=0)[1]["episode_id"], env.reset()[1]["episode_id"],
           env.reset()[1]["episode_id"]]
    assert ids == ["a", "b", "a"]
    env.close()
