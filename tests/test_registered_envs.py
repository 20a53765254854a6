"""Every env registered by ``pointnav_env`` passes the same contract: Gymnasium's and SB3's
env checkers, seeded determinism, pickling mid-episode, and an idempotent close. A newly
registered env without an entry in ``FAST_KWARGS`` fails here, so none is left out."""

from __future__ import annotations

import hashlib
import multiprocessing as mp
import pickle
import warnings
from concurrent.futures import ProcessPoolExecutor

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


DETERMINISM_STEPS = 200


def _rollout(env, seed: int, steps: int = 12) -> list[dict]:
    """Per step: the observation, reward and info of ``steps`` seeded random actions (the
    env's own episode ends are followed by a reset); the first entry is the reset's."""
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [{**obs, **_info_arrays(info)}]
    for _ in range(steps):
        action = int(rng.integers(1, env.action_space.n)) if env.action_space.n == 4 else \
            int(rng.integers(env.action_space.n))
        obs, reward, term, trunc, info = env.step(action)
        out.append({**obs, "_reward": np.float64(reward), **_info_arrays(info)})
        if term or trunc:
            obs, info = env.reset()
            out.append({**obs, **_info_arrays(info)})
    return out


def _info_arrays(info: dict) -> dict[str, np.ndarray]:
    return {f"_info/{k}": np.asarray(v) for k, v in info.items()}


def _digest(rollout: list[dict]) -> str:
    """sha256 over every key, dtype, shape and byte of a rollout."""
    h = hashlib.sha256()
    for step in rollout:
        for k in sorted(step):
            a = np.ascontiguousarray(step[k])
            h.update(f"{k}|{a.dtype}|{a.shape}|".encode())
            h.update(a.tobytes())
    return h.hexdigest()


def _rollout_digest(env_id: str, seed: int) -> str:
    """In a fresh process: the digest of a seeded rollout of ``env_id``."""
    import pointnav_env  # noqa: F401 - registers the envs (a spawned process starts bare)

    env = gym.make(env_id, **FAST_KWARGS[env_id])
    try:
        return _digest(_rollout(env, seed, DETERMINISM_STEPS))
    finally:
        env.close()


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
def test_seeded_determinism_in_one_and_across_processes(env_id):
    """Same seed: identical observations, rewards and infos for 200 steps, from two envs
    in this process and from one in a freshly spawned process; another seed differs."""
    envs = [gym.make(env_id, **FAST_KWARGS[env_id]) for _ in range(2)]
    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        other = pool.submit(_rollout_digest, env_id, 5)
        a, b = (_rollout(e, 5, DETERMINISM_STEPS) for e in envs)
        _same(a, b)
        assert other.result(timeout=600) == _digest(a)
    c = _rollout(envs[0], 6, 12)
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
