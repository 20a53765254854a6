"""RL with Stable-Baselines3: the waypoint env, a short PPO run, the learned local policy in
the navigator, and the end-to-end agent wrapper."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

import pointnav_env  # noqa: F401  (registers the envs)
from pointnav_env.waypoint_env import WaypointEnv, blocked_crop, goal_features


@pytest.fixture(scope="module")
def waypoint_env():
    return WaypointEnv("val", 2, catalog="none")


def test_check_env_passes(waypoint_env):
    with pytest.warns(UserWarning):  # SB3: a 32 x 32 'image' is below CnnPolicy's minimum
        check_env(waypoint_env)
    env = gym.make("IndoWaypoint-v0", split="val", num_scenes=1, catalog="none")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_forward_toward_a_goal_ahead_reaches_it(waypoint_env):
    env = waypoint_env
    env.reset(seed=0)
    nm = env.navmaps[env._k]
    for _ in range(200):  # a start with 1 m of free straight line ahead
        start = nm.sample_navigable_point(env.np_random)
        goal = start + np.array([1.0, 0.0])
        if nm.line_navigable(start, goal + np.array([0.2, 0.0])):
            break
    env.pose, env.goal, env.steps = (float(start[0]), float(start[1]), 0.0), goal, 0
    total, done = 0.0, False
    while not done:
        obs, r, term, trunc, info = env.step(0)
        total, done = total + r, term or trunc
    assert term and info["success"] and env.steps == 4
    assert total == pytest.approx(1.0 - np.hypot(*(goal - env.pose[:2])) - 0.04 + 1.0, abs=1e-6)


def test_goal_features_and_crop_orientation():
    f = goal_features((0.0, 0.0, math.pi / 2), np.array([-1.0, 0.0]))  # goal to the left
    assert f[0] == pytest.approx(1.0) and f[1] == pytest.approx(0.0, abs=1e-9)
    assert f[2] == pytest.approx(1.0)
    from pointnav_env.conventions import GridSpec
    grid = GridSpec(x_min=-2.0, y_max=2.0, resolution=0.05, shape=(80, 80))
    blocked = np.zeros(grid.shape, bool)
    r, c = grid.world_to_cell(np.array([0.0, 0.5]))  # 0.5 m north of the origin
    blocked[r, c] = True
    crop = blocked_crop(blocked, grid, (0.0, 0.0, math.pi / 2))[0]  # facing north
    rows, cols = np.nonzero(crop)
    assert len(rows) == 1 and rows[0] < 16 and cols[0] in (15, 16)  # ahead, centred


@pytest.mark.slow
def test_short_ppo_run_saves_reloads_and_acts(tmp_path, capsys):
    from experiments.train_local_policy import LocalPolicyConfig, train_local_policy

    cfg = LocalPolicyConfig(timesteps=256, n_envs=2, num_scenes=1, n_steps=64, batch_size=64,
                            eval_episodes=3, save_every=128, out=str(tmp_path / "lp"))
    summary = train_local_policy(cfg)
    assert summary["timesteps"] == 256  # two rollouts of 2 envs x 64 steps
    assert (tmp_path / "lp" / "last.zip").exists()
    # the reported evaluation is the saved policy's: re-evaluated from the file, the same
    from stable_baselines3 import PPO

    from experiments.train_local_policy import evaluate_policy

    saved = PPO.load(tmp_path / "lp" / "last.zip", device="cpu")
    again = evaluate_policy(lambda o: int(saved.predict(o, deterministic=True)[0]), cfg, 3)
    assert again == summary["eval_val"]
    from agents.learned_policy import LearnedLocalPolicy
    from agents.mappers import OracleMapper
    from agents.navigator import Navigator

    policy = LearnedLocalPolicy(tmp_path / "lp" / "last.zip")
    nav = Navigator(OracleMapper(), local_policy=policy)
    obs = {"pose": np.zeros(3, np.float32),
           "pointgoal_with_gps_compass": np.array([2.0, 0.3], np.float32),
           "local_map": np.full((128, 128), 2, np.uint8)}
    decided = []  # (action, observation) of every call to the learned policy
    act = policy.act

    def spy(pose, goal, context):
        decided.append((act(pose, goal, context), policy.observation(pose, goal, context)))
        return decided[-1][0]

    policy.act = spy
    actions = [nav.act(obs) for _ in range(6)]
    # after the initial turns, the navigator acts as the saved PPO policy decides
    assert decided and actions[-len(decided):] == [a for a, _ in decided]
    from pointnav_env.waypoint_env import TO_POINTNAV
    assert [a for a, _ in decided] == [
        TO_POINTNAV[int(saved.predict(o, deterministic=True)[0])] for _, o in decided]
    with pytest.raises(FileNotFoundError, match="heuristic"):
        LearnedLocalPolicy(tmp_path / "none.zip")
    from dataclasses import replace

    capsys.readouterr()
    more = train_local_policy(replace(cfg, timesteps=512))  # the same folder: resumes
    assert "resuming" in capsys.readouterr().out
    assert more["timesteps"] == 512 and more["train_seconds"] >= summary["train_seconds"]


@pytest.mark.slow
def test_end_to_end_ppo_trains_saves_and_evaluates(tmp_path):
    from experiments import pointnav, train_e2e

    out = tmp_path / "e2e"
    # trained on 64 px frames, evaluated on the table's 128 px ones (the agent resizes)
    assert train_e2e.main(["--timesteps", "128", "--n-envs", "1", "--num-scenes", "1",
                           "--image-size", "64", "--n-steps", "64", "--batch-size", "64",
                           "--out", str(out)]) == 0
    assert (out / "last.zip").exists() and (out / "summary.json").exists()
    res = tmp_path / "pn"
    assert pointnav.main(["--agent", "ppo", "--checkpoint", f"ppo={out / 'last.zip'}",
                          "--episodes-per-difficulty", "1", "--num-scenes", "2",
                          "--max-steps", "20", "--no-follower", "--out", str(res)]) == 0
    import json
    recs = [json.loads(x) for x in (res / "episodes_ppo.jsonl").read_text().splitlines()]
    assert len(recs) == 3 and all(r["error"] is None and r["steps"] <= 20 for r in recs)
    from agents.e2e import EndToEndAgent

    obs = {"rgb": np.zeros((128, 128, 3), np.uint8),
           "pointgoal_with_gps_compass": np.array([3.0, 0.4], np.float32)}
    greedy = EndToEndAgent(out / "last.zip", deterministic=True)
    probs = greedy.action_probabilities(
        {"rgb": np.zeros((64, 64, 3), np.uint8),
         "pointgoal_with_gps_compass": obs["pointgoal_with_gps_compass"]})
    assert probs.shape == (3,) and probs.sum() == pytest.approx(1.0, abs=1e-5)
    assert greedy.act(obs) == 1 + int(np.argmax(probs))  # forward/left/right -> PointNav 1/2/3
    a, b = EndToEndAgent(out / "last.zip", seed=7), EndToEndAgent(out / "last.zip", seed=7)
    assert [a.act(obs) for _ in range(20)] == [b.act(obs) for _ in range(20)]  # seeded


def test_end_to_end_agent_rejects_a_corrupt_policy(tmp_path):
    from agents.e2e import EndToEndAgent

    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a Stable-Baselines3 PPO policy"):
        EndToEndAgent(bad)
    with pytest.raises(FileNotFoundError, match="train_e2e"):
        EndToEndAgent(tmp_path / "missing.zip")


def test_end_to_end_stop_rule_and_wrapper():
    import gymnasium as gym

    from agents.e2e import AutoStop, rule_action

    assert rule_action(np.array([0.1, 0.0]), 0) == 0          # goal reached: STOP
    assert [rule_action(np.array([2.0, 0.5]), m) for m in range(3)] == [1, 2, 3]
    env = AutoStop(gym.make("IndoPointNav-v0", split="val", num_scenes=1, catalog="none",
                            sensors=("pointgoal_with_gps_compass",), disable_env_checker=True))
    assert env.action_space == gym.spaces.Discrete(3)
    env.reset(seed=0)
    _, _, term, _, info = env.step(0)
    assert not term and info["distance_to_goal"] > 0.2        # far from the goal: a motion
    env.close()


def test_served_local_policy_sees_what_the_waypoint_env_trains_on(waypoint_env):
    """Train/serve parity: the navigator's PolicyContext (a window of its blocked cells and
    its last action) gives the learned local policy the waypoint env's observation of the
    same blocked map, pose, goal and previous action."""
    from agents.learned_policy import LearnedLocalPolicy
    from agents.local_policy import PolicyContext
    from pointnav_env.actions import Action
    from pointnav_env.conventions import GridSpec

    env = waypoint_env
    env.reset(seed=3)
    env.step(1)  # a turn: the previous action is TURN_LEFT
    trained = env._obs()
    blocked, grid = env.blocked[env._k], env.navmaps[env._k].grid

    def window(xy: np.ndarray, h: int):
        r, c = grid.world_to_cell(np.asarray(xy))
        lo_r, lo_c = max(r - h, 0), max(c - h, 0)
        sub = blocked[lo_r:r + h + 1, lo_c:c + h + 1]
        return sub, GridSpec(x_min=grid.x_min + lo_c * grid.resolution,
                             y_max=grid.y_max - lo_r * grid.resolution,
                             resolution=grid.resolution, shape=sub.shape)

    policy = LearnedLocalPolicy.__new__(LearnedLocalPolicy)  # observation() needs no model
    served = policy.observation(np.array(env.pose), env.goal,
                                PolicyContext(Action.TURN_LEFT, window))
    assert served.keys() == trained.keys()
    np.testing.assert_allclose(served["goal"], trained["goal"], atol=1e-6)
    np.testing.assert_array_equal(served["prev_action"], trained["prev_action"])
    assert trained["prev_action"][1] == 1.0  # TURN_LEFT is MOVES[1]
    np.testing.assert_array_equal(served["map"], trained["map"])
