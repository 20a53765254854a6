"""train_map_ppo: a short run trains, checkpoints and resumes; the shipped policy-only file
carries the weights and the step count to a fresh output folder; bad options fail early."""

from __future__ import annotations

import json

import pytest
import torch

from experiments import train_map_ppo

ARGS = ["--timesteps", "256", "--n-envs", "2", "--num-scenes", "1", "--n-steps", "64",
        "--batch-size", "64", "--n-epochs", "1", "--save-every", "128"]


def test_train_resume_ship_and_resume_from_shipped(tmp_path, monkeypatch):
    from stable_baselines3 import PPO

    shipped = tmp_path / "weights" / "map_ppo.pt"
    monkeypatch.setattr(train_map_ppo, "SHIPPED", shipped)
    out = tmp_path / "run"
    assert train_map_ppo.main([*ARGS, "--out", str(out), "--map-errors", "none"]) == 0
    first = json.loads((out / "summary.json").read_text())
    assert first["timesteps"] >= 256 and (out / "last.zip").exists()
    # rerun with a larger budget: resumes from last.zip, the clock keeps counting
    more = [a if a != "256" else "384" for a in ARGS]
    assert train_map_ppo.main([*more, "--out", str(out), "--ship"]) == 0
    second = json.loads((out / "summary.json").read_text())
    assert second["timesteps"] >= 384 and second["train_seconds"] >= first["train_seconds"]
    assert shipped.exists() and json.loads(shipped.with_suffix(".json").read_text())[
        "timesteps"] == second["timesteps"]
    assert shipped.stat().st_size < 2_000_000  # the policy alone, committable
    # a fresh folder starts from the shipped weights and step count
    trained = PPO.load(out / "last.zip", device="cpu").policy.state_dict()
    fresh = tmp_path / "fresh"
    cfg = train_map_ppo.MapPPOConfig(n_envs=1, num_scenes=1, out=str(fresh))
    from stable_baselines3.common.vec_env import DummyVecEnv

    vec = DummyVecEnv([lambda: train_map_ppo.make_env(cfg, 0)])
    model = train_map_ppo.build_model(cfg, vec, shipped)
    assert model.num_timesteps == second["timesteps"]
    for k, v in model.policy.state_dict().items():
        assert torch.equal(v, trained[k]), k
    assert json.loads((fresh / "clock.json").read_text())["timesteps"] == second["timesteps"]
    vec.close()


def test_bad_map_errors_fail_before_building_envs(tmp_path):
    with pytest.raises(ValueError, match="--map-errors must be one of"):
        train_map_ppo.main([*ARGS, "--out", str(tmp_path), "--map-errors", "lidar"])
    cfg = train_map_ppo.MapPPOConfig(map_errors="mix")
    assert [train_map_ppo.env_errors(cfg, r) for r in range(5)] == [
        None, "indolayout", "occant", "ans", None]


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory):
    """A map-PPO policy trained for a few hundred steps, shipped into a temp folder."""
    tmp = tmp_path_factory.mktemp("map_ppo")
    old = train_map_ppo.SHIPPED
    train_map_ppo.SHIPPED = tmp / "map_ppo.pt"
    try:
        assert train_map_ppo.main([*ARGS, "--out", str(tmp / "run"), "--ship"]) == 0
    finally:
        train_map_ppo.SHIPPED = old
    return tmp / "map_ppo.pt"


def test_agent_sees_what_indomapnav_shows_with_the_oracle(tiny_policy):
    """MapPPOAgent with the oracle mapper in IndoPointNav-v0 builds, step for step, the
    observation IndoMapNav-v0 gives for the same actions."""
    import gymnasium as gym
    import numpy as np

    import agents  # noqa: F401
    from agents.map_ppo import MapPPOAgent
    from agents.mappers import make_mapper
    from pointnav_env.measures import STOP

    kw = {"split": "val", "num_scenes": 1}
    real = gym.make("IndoPointNav-v0", sensors=("local_map", "pose",
                                                "pointgoal_with_gps_compass"), **kw)
    mapnav = gym.make("IndoMapNav-v0", **kw)
    agent = MapPPOAgent(make_mapper("oracle"), tiny_policy, seed=3)
    obs, _ = real.reset(seed=2)
    expect, _ = mapnav.reset(seed=2)
    agent.reset(seed=2)
    for _ in range(25):
        action = agent.act(obs)
        seen = agent.memory.observation(obs["pointgoal_with_gps_compass"])
        for k, v in expect.items():
            assert np.array_equal(seen[k], v), k
        if action == STOP:
            break
        obs, *_ = real.step(action)
        expect, *_ = mapnav.step(action)


def test_pointnav_runs_map_ppo_rows_beside_the_navigator(tiny_policy, tmp_path):
    from experiments import pointnav

    out = tmp_path / "pn"
    args = ["--mapper", "oracle", "--agent", "map_ppo", "--checkpoint",
            f"map_ppo={tiny_policy}", "--episodes-per-difficulty", "1", "--num-scenes", "1",
            "--max-steps", "40", "--no-follower", "--out", str(out)]
    assert pointnav.main(args) == 0
    recs = [json.loads(x) for x in (out / "episodes_oracle@map_ppo.jsonl").read_text()
            .splitlines()]
    assert len(recs) == 3 and all(r["error"] is None and r["steps"] <= 40 for r in recs)
    assert (out / "episodes_oracle.jsonl").exists()  # the A* navigator, paired
    rows = json.loads((out / "pointnav.json").read_text())["rows"]
    assert {"oracle@map_ppo", "oracle"} <= {r["key"] for r in rows}
    assert "oracle map -> map PPO" in {r["agent"] for r in rows}
    with pytest.raises(SystemExit):
        pointnav.main(["--agent", "lidar_ppo", "--out", str(tmp_path / "x")])
