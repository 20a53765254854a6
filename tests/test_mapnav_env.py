"""IndoMapNav-v0: the render-free map equals the navigator's, the task is IndoPointNav-v0's,
the env checkers pass, and it is deterministic."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import agents  # noqa: F401  (registers IndoMapNav-v0)
from agents.global_map import classes_to_channels, probs_to_channels
from agents.map_kernels import refresh_map_bits, unpack_planes
from agents.mapnav_env import CHANNELS
from agents.mappers import make_mapper, one_hot
from agents.navigator import Navigator
from pointnav_env.measures import STOP

KW = {"split": "val", "num_scenes": 2}


def test_class_channels_equal_the_oracles_probability_channels():
    rng = np.random.default_rng(0)
    classes = rng.integers(0, 3, (128, 128)).astype(np.uint8)
    assert np.array_equal(classes_to_channels(classes), probs_to_channels(one_hot(classes)))


def test_map_equals_the_navigators_cell_for_cell():
    """The navigator with the oracle mapper acts; the same actions replayed in IndoMapNav-v0
    build the same global map and trail at every step."""
    pointnav = gym.make("IndoPointNav-v0", sensors=("local_map", "pose",
                                                    "pointgoal_with_gps_compass"), **KW)
    mapnav = gym.make("IndoMapNav-v0", **KW)
    nav = Navigator(make_mapper("oracle"))
    obs, _ = pointnav.reset(seed=4)
    mapnav.reset(seed=4)
    assert mapnav.unwrapped.episode.episode_id == pointnav.unwrapped.episode.episode_id
    changed = 0
    for t in range(60):
        action = nav.act(obs)
        m = mapnav.unwrapped
        assert np.array_equal(m.global_map, nav.state.global_map), t
        assert np.array_equal(m.trail, nav.state.visited), t
        if action == STOP:
            break
        obs, r1, term1, trunc1, _ = pointnav.step(action)
        _, r2, term2, trunc2, info = mapnav.step(action)
        assert (r1, term1, trunc1) == (r2, term2, trunc2)
        changed += int(t > 0)
        if term1 or trunc1:
            break
    assert changed > 20 and m.global_map[1].sum() > 100  # it moved and mapped


def test_observation_layers_and_crops():
    env = gym.make("IndoMapNav-v0", **KW)
    obs, _ = env.reset(seed=1)
    e = env.unwrapped
    layers = e.layers()
    assert np.array_equal(unpack_planes(e.bits, 5, 1) > 0, layers)  # the bit planes are the layers
    for _ in range(12):
        obs, *_ = env.step(1)
    layers = e.layers()
    assert np.array_equal(unpack_planes(e.bits, 5, 1) > 0, layers)
    fine, coarse = obs["map_fine"], obs["map_coarse"]
    assert fine.shape == coarse.shape == (len(CHANNELS), 64, 64)
    assert set(np.unique(fine)) <= {0, 255}
    k = CHANNELS.index
    # the agent stands on its trail at the crop centre, on explored ground
    assert fine[k("trail"), 31:33, 31:33].any() and fine[k("explored"), 28:36, 28:36].all()
    # free = explored and not obstacle (the coarse scale ORs 4 x 4 blocks: a cell may be both)
    assert np.array_equal(fine[k("free")] > 0, (fine[k("explored")] > 0)
                          & ~(fine[k("obstacle")] > 0))
    assert coarse[k("explored")].sum() > fine[k("explored")].sum() / 16
    assert np.allclose(np.linalg.norm(obs["goal"][1:]), 1.0) and obs["goal"][0] > 0
    assert obs["prev_action"].tolist() == [0, 1, 0, 0, 0]


def test_bit_plane_kernels():
    rng = np.random.default_rng(0)
    bits = rng.integers(0, 32, (8, 8)).astype(np.uint8)
    pooled = unpack_planes(bits, 5, 4)
    block = np.bitwise_or.reduce(bits[4:8, 0:4].ravel())
    assert pooled.shape == (5, 2, 2)
    assert pooled[:, 1, 0].tolist() == [255 * ((block >> k) & 1) for k in range(5)]
    assert np.array_equal(unpack_planes(bits, 5, 1),
                          255 * ((bits[None] >> np.arange(5)[:, None, None]) & 1))
    window = rng.choice(np.float32([0.0, 0.3, 0.6, 0.61, 1.0]), (2, 8, 8))
    out = bits.copy()
    refresh_map_bits(out, window, 0.6, 0b11000)
    explored = window[1] > 0.6
    obstacle = explored & (window[0] > 0.6)
    expect = (bits & 0b11000) | obstacle | ((explored & ~obstacle) << 1) | (explored << 2)
    assert np.array_equal(out, expect)


def test_env_checkers_and_determinism():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("IndoMapNav-v0", **KW)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    a, b = gym.make("IndoMapNav-v0", **KW), gym.make("IndoMapNav-v0", **KW)
    oa, _ = a.reset(seed=7)
    ob, _ = b.reset(seed=7)
    rng = np.random.default_rng(0)
    for _ in range(40):
        act = int(rng.integers(1, 4))
        for (k, va) in oa.items():
            assert np.array_equal(va, ob[k]), k
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        assert ra == rb
    with pytest.raises(ValueError, match="chooses its own sensors"):
        gym.make("IndoMapNav-v0", sensors=("rgb",), **KW)


def test_mapper_errors_corrupt_the_map_deterministically():
    """With an error model the map differs from the clean one, the same way in two envs and
    as ErrorModelMapper's maps registered by hand; the identity model changes nothing."""
    from agents.global_map import new_global_map, register_into
    from agents.map_errors import CLASSES, ErrorModel, n_bins

    conf = np.tile(np.eye(CLASSES), (n_bins(), 1, 1))
    conf[:, 2] = [0.1, 0.2, 0.7]  # free cells called unknown 10 %, occupied 20 %
    noisy = ErrorModel(conf, sigma=2.0)
    ident = ErrorModel(np.tile(np.eye(CLASSES), (n_bins(), 1, 1)))
    envs = {name: gym.make("IndoMapNav-v0", map_errors=model, **KW).unwrapped
            for name, model in [("clean", None), ("ident", ident), ("a", noisy), ("b", noisy)]}
    plain = gym.make("IndoPointNav-v0", sensors=("local_map", "pose"), **KW)
    obs, _ = plain.reset(seed=3)
    for e in envs.values():
        e.reset(seed=3)
    by_hand = new_global_map(envs["a"].map_config)
    for t in range(15):
        register_into(by_hand, probs_to_channels(one_hot(noisy.corrupt_frame(obs["local_map"]))),
                      tuple(obs["pose"]), envs["a"].map_config)
        act = 1 if t % 3 else 2
        obs, *_ = plain.step(act)
        for e in envs.values():
            e.step(act)
    g = {k: e.global_map for k, e in envs.items()}
    assert np.array_equal(g["clean"], g["ident"]) and np.array_equal(g["a"], g["b"])
    assert not np.array_equal(g["clean"], g["a"])
    register_into(by_hand, probs_to_channels(one_hot(noisy.corrupt_frame(obs["local_map"]))),
                  tuple(obs["pose"]), envs["a"].map_config)
    assert np.array_equal(by_hand, g["a"])
    hallucinated = (g["a"][0] > 0.6) & (g["a"][1] > 0.6) & ~((g["clean"][0] > 0.6)
                                                            & (g["clean"][1] > 0.6))
    assert hallucinated.sum() > 20
