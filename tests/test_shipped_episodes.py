"""The shipped episode files: well-formed for their names, and (slow) exactly what the
generator gives for those parameters today."""

from __future__ import annotations

import re
from collections import Counter

import numpy as np
import pytest

from pointnav_env.episodes import generate_split_episodes, load_episodes
from pointnav_env.scene_sets import split_scene_ids
from pointnav_env.shipped_episodes import shipped_episode_file, shipped_episode_sets

NAME = re.compile(r"(?P<split>\w+)_scenes(?P<n>\d+)_per(?P<k>\d+)_seed(?P<seed>\d+)\.json\.gz")


def params(name: str) -> tuple[str, int, int, int]:
    m = NAME.fullmatch(name)
    assert m, f"bad shipped file name {name}"
    return m["split"], int(m["n"]), int(m["k"]), int(m["seed"])


def test_the_readme_runs_have_shipped_episodes() -> None:
    assert shipped_episode_file("val", 10, 4, 0) is not None      # the main job
    assert shipped_episode_file("val", 20, 30, 0) is not None     # the full comparison
    assert shipped_episode_file("val", 20, 31, 0) is None


@pytest.mark.parametrize("name", shipped_episode_sets())
def test_shipped_file_matches_its_name(name: str) -> None:
    split, n, k, seed = params(name)
    eps = load_episodes(shipped_episode_file(split, n, k, seed))
    assert Counter(e.difficulty for e in eps) == {"easy": k, "medium": k, "hard": k}
    assert {e.scene_id for e in eps} <= set(split_scene_ids(split, n))
    assert [e.episode_id for e in eps] == [str(i) for i in range(3 * k)]


@pytest.mark.slow
@pytest.mark.parametrize("name", shipped_episode_sets())
def test_shipped_file_equals_a_fresh_generation(name: str) -> None:
    split, n, k, seed = params(name)
    shipped = load_episodes(shipped_episode_file(split, n, k, seed))
    fresh = generate_split_episodes(split, k, num_scenes=n, seed=seed, progress=False)
    assert len(fresh) == len(shipped)
    for a, b in zip(fresh, shipped, strict=False):
        assert (a.episode_id, a.scene_id, a.difficulty) == (b.episode_id, b.scene_id, b.difficulty)
        np.testing.assert_allclose(a.start_position, b.start_position, atol=1e-5)
        np.testing.assert_allclose(a.goal_position, b.goal_position, atol=1e-5)
        assert a.start_yaw == pytest.approx(b.start_yaw, abs=1e-5)
        assert a.geodesic_distance == pytest.approx(b.geodesic_distance, abs=1e-4)
