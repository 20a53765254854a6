"""Every env registered by ``pointnav_env`` passes the same contract: Gymnasium's and SB3's
env checkers, seeded determinism, pickling mid-episode, and an idempotent close. A newly
registered env without an entry in ``FAST_KWARGS`` fails here, so none is left out."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import registry

import pointnav_env

FAST_KWARGS = {
    pointnav_env.ENV_ID: dict(split="val", num_scenes=2, catalog="none",
                              sensors=("rgb", "depth", "pointgoal_with_gps_compass", "pose")),
    pointnav_env.WAYPOINT_ENV_ID: dict(split="val", num_scenes=2, catalog="none"),
}
OURS = sorted(k for k, spec in registry.items()
              if isinstance(spec.entry_point, str) and spec.entry_point.startswith("pointnav_env."))


def test_every_registered_env_is_covered():
    assert set(OURS) == set(FAST_KWARGS)


def _rollout(env, seed: int, steps: int = 12):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    for _ in range(steps):
        action = int(rng.integers(1, env.action_space.n)) if env.action_space.n == 4 else \
            int(rng.integers(env.action_space.n))
        obs, reward, term, trunc, _ = env.step(action)
        out.append({**obs, "_reward": np.float64(reward)})
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return out


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=False):
        assert x.keys() == y.keys()
        for k in x:
            np.testing.assert_array_equal(x[k], y[k], err_msg=k)


@pytest.mark.parametrize("env_id", OURS)
def test_env_checkers(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, **FAST_KWARGS[env_id]).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # the waypoint env's goal distance is unbounded above, as the shipped local policy
        # was trained with (SB3 compares spaces when a policy is given an env)
        warnings.filterwarnings("ignore", message=".*maximum value is infinity.*")
        # SB3's CnnPolicy advice on image-shaped spaces (float depth in metres, the waypoint
        # env's float 0/1 occupancy crop below CnnPolicy's minimum size): not an API error
        warnings.filterwarnings(
            "ignore", message=".*(is an image|minimal resolution for an image).*"
        )
        check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", OURS)
def test_seeded_determinism_and_seed_sensitivity(env_id):
    envs = [gym.make(env_id, **FAST_KWARGS[env_id]) for _ in range(2)]
    a, b = _rollout(envs[0], 5), _rollout(envs[1], 5)
    _same(a, b)
    c = _rollout(envs[0], 6)
    assert any(
        not np.array_equal(x[k], y[k]) for x, y in zip(a, c, strict=False) for k in x if k in y
    )
    for e in envs:
        e.close()


@pytest.mark.parametrize("env_id", OURS)
def test_pickle_mid_episode_and_close_twice(env_id):
    env = gym.make(env_id, **FAST_KWARGS[env_id]).unwrapped
    env.reset(seed=3)
    for _ in range(3):
        env.step(1)
    clone = pickle.loads(pickle.dumps(env))
    o1, r1, *_ = env.step(1)
    o2, r2, *_ = clone.step(1)
    for k in o1:
        np.testing.assert_array_equal(o1[k], o2[k], err_msg=k)
    assert r1 == r2
    for e in (env, clone):
        e.close()
        e.close()  # idempotent
