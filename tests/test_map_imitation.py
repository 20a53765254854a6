"""train_map_imitation: packed maps round-trip, returns are discounted sums, the teacher acts
as the navigator does in the rendered env, behaviour cloning learns a labelling rule, and a
run resumes by iteration and hands its policy to train_map_ppo."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

import agents  # noqa: F401  (registers IndoMapNav-v0)
from agents.e2e import MOTIONS
from agents.map_teacher import NavigatorTeacher
from agents.mappers import make_mapper
from agents.navigator import Navigator
from experiments import train_map_imitation as imitation
from pointnav_env.measures import STOP

KW = {"split": "val", "num_scenes": 2}


def test_packed_maps_round_trip():
    rng = np.random.default_rng(0)
    obs = {k: (rng.random((5, 64, 64)) < 0.3).astype(np.uint8) * 255
           for k in imitation.MAP_KEYS}
    packed = imitation.pack_maps(obs)
    assert packed.shape == (2, 64, 64) and packed.dtype == np.uint8
    back = imitation.unpack_maps(packed[None])
    for k in imitation.MAP_KEYS:
        assert back[k].dtype == np.uint8 and np.array_equal(back[k][0], obs[k])
    # with the goal field as a sixth, graded channel
    with_field = {k: np.concatenate([v, rng.integers(0, 256, (1, 64, 64), dtype=np.uint8)])
                  for k, v in obs.items()}
    back = imitation.unpack_maps(imitation.pack_maps(with_field)[None],
                                 imitation.field_maps(with_field)[None])
    for k in imitation.MAP_KEYS:
        assert np.array_equal(back[k][0], with_field[k])


def test_discounted_returns():
    assert np.allclose(imitation.discounted_returns([1.0, 0.0, 2.0], 0.5), [1.5, 1.0, 2.0])
    assert imitation.discounted_returns([], 0.9).shape == (0,)
    assert np.allclose(imitation.discounted_returns([1.0, 0.0], 0.5, bootstrap=4.0), [2.0, 2.0])


def test_teacher_driving_indomapnav_acts_as_the_navigator_in_the_rendered_env():
    """The navigator with the oracle mapper in IndoPointNav-v0, and the teacher executing its
    own labels in IndoMapNav-v0 on the same episode, take the same actions."""
    pointnav = gym.make("IndoPointNav-v0", sensors=("local_map", "pose",
                                                    "pointgoal_with_gps_compass"), **KW)
    mapnav = gym.make("IndoMapNav-v0", **KW)
    nav, teacher = Navigator(make_mapper("oracle"), seed=3), NavigatorTeacher(seed=3)
    obs, _ = pointnav.reset(seed=7)
    mapnav.reset(seed=7)
    nav.reset(seed=11)
    teacher.reset(seed=11)
    for t in range(80):
        action = nav.act(obs)
        label = teacher.label(mapnav.unwrapped.sensors)
        if action == STOP:
            assert label is None, t
            break
        assert MOTIONS[label] == action, t
        obs, *_, term, trunc, _ = pointnav.step(action)
        mapnav.step(action)
        teacher.executed(action)
        if term or trunc:
            break
    assert t > 20


def _rule_dataset(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Samples whose label follows the goal's bearing: ahead -> forward, left -> left, right
    -> right; random maps."""
    phi = rng.uniform(-np.pi, np.pi, n)
    labels = np.where(np.abs(phi) < 0.5, 0, np.where(phi > 0, 1, 2))
    return {"maps": rng.integers(0, 32, (n, 2, 64, 64), dtype=np.uint8),
            "goal": np.stack([rng.uniform(1, 5, n), np.cos(phi), np.sin(phi)], 1
                             ).astype(np.float32),
            "prev_action": np.eye(5, dtype=np.float32)[rng.integers(0, 5, n)],
            "labels": labels.astype(np.int64),
            "returns": rng.normal(0, 1, n).astype(np.float32)}


def cfg_epochs(cfg: imitation.ImitationConfig, epochs: int) -> imitation.ImitationConfig:
    from dataclasses import replace

    return replace(cfg, epochs=epochs)


def test_fit_learns_a_labelling_rule():
    cfg = imitation.ImitationConfig(epochs=40, batch_size=64, lr=2e-3, n_envs=1,
                                    num_scenes=1, map_errors="none")
    envs = imitation.make_envs(cfg)
    policy = imitation.new_policy(cfg, envs)
    rng = np.random.default_rng(0)
    data = _rule_dataset(256, rng)
    frozen = torch.optim.SGD(policy.parameters(), lr=0.0)  # measures, changes nothing
    before = imitation.fit(policy, data, cfg_epochs(cfg, 1), frozen, rng)
    after = imitation.fit(policy, data, cfg, torch.optim.Adam(policy.parameters(), lr=cfg.lr),
                          rng)
    assert after["agreement"] > 0.9 > before["agreement"] + 0.2
    assert after["policy_loss"] < 0.5 * before["policy_loss"]


def test_run_resumes_by_iteration_and_starts_ppo(tmp_path):
    out = tmp_path / "imi"
    args = ["--steps-per-iteration", "240", "--n-envs", "2", "--num-scenes", "1",
            "--epochs", "1", "--map-errors", "none", "--out", str(out), "--threads", "1"]
    assert imitation.main(["--iterations", "1", *args]) == 0
    first = (out / "data_0.npz").read_bytes()
    assert imitation.main(["--iterations", "2", *args]) == 0
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [e["iteration"] for e in log] == [0, 1]
    assert log[0]["teacher_share"] > 0.9 and log[1]["teacher_share"] < 0.8
    assert (out / "data_0.npz").read_bytes() == first  # the finished iteration was kept
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["log"]) == 2 and "code_version" in summary
    # PPO starts from its weights
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy
    from stable_baselines3.common.vec_env import DummyVecEnv

    from experiments import train_map_ppo

    cfg = train_map_ppo.MapPPOConfig(n_envs=1, num_scenes=1, out=str(tmp_path / "ppo"),
                                     init_from=str(out / "policy.pt"))
    vec = DummyVecEnv([lambda: train_map_ppo.make_env(cfg, 0)])
    model = train_map_ppo.build_model(cfg, vec, None)
    expected = MultiInputActorCriticPolicy.load(out / "policy.pt", device="cpu").state_dict()
    assert model.num_timesteps == 0
    for k, v in model.policy.state_dict().items():
        assert torch.equal(v, expected[k]), k
    vec.close()


def test_init_from_a_file_that_is_not_a_policy_fails_clearly(tmp_path):
    from experiments import train_map_ppo

    bad = tmp_path / "policy.pt"
    bad.write_bytes(b"not a policy")
    with pytest.raises(ValueError, match="is not an SB3 policy file"):
        train_map_ppo.load_policy_weights(bad)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        train_map_ppo.load_policy_weights(tmp_path / "missing.pt")


def test_eval_map_policy_counts_episodes_by_difficulty_and_repeats(tmp_path):
    from experiments import eval_map_policy

    cfg = imitation.ImitationConfig(n_envs=1, num_scenes=1, map_errors="none")
    path = tmp_path / "policy.pt"
    imitation.new_policy(cfg, imitation.make_envs(cfg)).save(path)
    ecfg = eval_map_policy.EvalConfig(episodes=3, n_envs=3, num_scenes=2, deterministic=True)
    first = eval_map_policy.evaluate(str(path), ecfg)
    assert first["overall"]["n"] == 3
    assert sum(first[d]["n"] for d in ("easy", "medium", "hard") if d in first) == 3
    assert 0.0 <= first["overall"]["spl"] <= first["overall"]["success"] <= 1.0
    assert eval_map_policy.evaluate(str(path), ecfg) == first


def test_agent_keeps_the_goal_field_its_policy_was_trained_with(tmp_path):
    from agents.map_ppo import MapPPOAgent

    for goal_field in (False, True):
        cfg = imitation.ImitationConfig(n_envs=1, num_scenes=1, map_errors="none",
                                        goal_field=goal_field)
        envs = imitation.make_envs(cfg)
        assert envs[0].observation_space["map_fine"].shape[0] == 5 + int(goal_field)
        path = tmp_path / f"policy_{goal_field}.pt"
        imitation.new_policy(cfg, envs).save(path)
        agent = MapPPOAgent(make_mapper("oracle"), path)
        assert agent.memory.goal_field is goal_field
