"""The navigation-walk frame source (indolayout.data.navwalk) and the unfiltered ``nav``
splits: only env actions, deterministic, frames in front of obstacles and collisions kept,
and ``+``-joined splits in the loader."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from indolayout.data import format as fmt
from indolayout.data.dataset import IndoSceneDataset
from indolayout.data.explore import VALID_ACTIONS, make_house_env
from indolayout.data.generate import (
    FilterConfig,
    filter_reason,
    generate_dataset,
    get_preset,
    split_dir,
)
from indolayout.data.navwalk import NavigationWalker, NavWalkConfig
from indolayout.data.splits import DATASET_SPLITS, get_split
from pointnav_env.scenes.house import generate_house

SEED = 16_000_000  # nav/train's first house


@pytest.fixture(scope="module")
def house():
    return generate_house(SEED, get_split("nav/train").params, catalog=None)


def _walk(house, config: NavWalkConfig, seed: int = 0):
    env = make_house_env(f"house/{SEED}", house, image_size=48)
    try:
        w = NavigationWalker(env, f"house/{SEED}", np.random.default_rng(seed), config)
        steps = [(s.action, s.collided, s.x, s.y, s.yaw,
                  filter_reason(s.obs, FilterConfig())) for s in w.run()]
        goals = env.episode.geodesic_distance
    finally:
        env.close()
    return steps, w, goals


def test_walk_is_deterministic_and_uses_env_actions(house):
    cfg = NavWalkConfig(max_steps=120)
    a, wa, _ = _walk(house, cfg, seed=3)
    b, wb, _ = _walk(house, cfg, seed=3)
    c, _, _ = _walk(house, cfg, seed=4)
    assert len(a) == 121 and a[0][0] is None
    assert {s[0] for s in a[1:]} <= set(VALID_ACTIONS)
    assert a == b and wa.actions == wb.actions
    assert [s[0] for s in a] != [s[0] for s in c]


@pytest.mark.slow
def test_unperturbed_walk_reaches_goals_and_rarely_collides(house):
    """The follower alone simulates each forward step and seldom collides (a step clipped
    at a corner counts), so a walk with no perturbation chains several reached episodes."""
    cfg = NavWalkConfig(max_steps=400, random_action_prob=0.0, spin_prob=0.0,
                        wall_run_prob=0.0, goal_distance=(1.0, 3.0))
    steps, w, _ = _walk(house, cfg)
    assert w.collisions == sum(s[1] for s in steps) <= 2
    assert w.episodes >= 3


def test_wall_runs_give_collisions_and_near_obstacle_frames(house):
    cfg = NavWalkConfig(max_steps=300, wall_run_prob=0.2, spin_prob=0.0, random_action_prob=0.0)
    steps, w, _ = _walk(house, cfg)
    assert w.collisions >= 5
    near = sum(s[5] == "near_obstacle" for s in steps)
    assert near >= 0.1 * len(steps)  # views the thesis' filter would drop
    # a collision is followed by the dwell at the obstacle: a turn, then a forward attempt
    i = next(k for k, s in enumerate(steps) if s[1] and k + 2 < len(steps))
    assert steps[i + 1][0] != steps[i][0] or steps[i + 1][1]


def test_bad_walk_config_is_refused():
    with pytest.raises(ValueError, match="probabilities"):
        NavWalkConfig(spin_prob=1.5)
    with pytest.raises(ValueError, match="goal_distance"):
        NavWalkConfig(goal_distance=(3.0, 1.0))


def test_nav_splits_are_unfiltered_and_load_joined(tmp_path):
    assert get_split("nav/train").source == "navigation"
    assert get_split("main/train").source == "explore"
    with pytest.raises(ValueError, match="frame source"):
        dataclasses.replace(get_split("nav/train"), source="teleport")
    seeds = {k: set(s.house_seeds(2000)) for k, s in DATASET_SPLITS.items()}
    assert not seeds["nav/train"] & seeds["nav/val"] and not seeds["nav/val"] & seeds["main/val"]

    cfg = dataclasses.replace(get_preset("tiny"), catalog="none", frames_per_house=30,
                              houses_per_split={"nav/val": 1, "main/val": 1},
                              navwalk=NavWalkConfig(wall_run_prob=0.2))
    man = generate_dataset(cfg, tmp_path, progress=False)
    assert man["nav/val"]["config"]["source"] == "navigation"
    assert "navwalk" in man["nav/val"]["config"] and "navwalk" not in man["main/val"]["config"]
    folder = next(split_dir(tmp_path, "nav/val").glob("house_*"))
    info = fmt.read_house_json(folder)
    poses = fmt.read_poses(folder)
    # nothing dropped: every recorded step (one in record_every) is a frame
    assert info["num_frames"] == info["filter"]["recorded"] == 30 == len(poses)
    assert all(info["filter"][k] == 0 for k in ("near_obstacle", "low_depth_variance",
                                                "mostly_unknown"))
    would = info["unfiltered"]
    assert sum(p["unfiltered"] is not None for p in poses) == sum(
        would[k] for k in ("near_obstacle", "low_depth_variance", "mostly_unknown"))
    assert would["collisions"] >= sum(p["collided"] for p in poses)

    a = IndoSceneDataset(tmp_path, "nav/val")
    b = IndoSceneDataset(tmp_path, "main/val")
    both = IndoSceneDataset(tmp_path, "main/val+nav/val")
    assert len(both) == len(a) + len(b)
    np.testing.assert_array_equal(both[len(b)]["layout"], a[0]["layout"])
    with pytest.raises(ValueError, match="join split names"):
        IndoSceneDataset(tmp_path, "main/val+")
