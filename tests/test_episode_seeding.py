"""Per-episode seeding: a noisy episode's record depends on the episode and the run seed,
not on which worker plays it or what it played before."""

from __future__ import annotations

import dataclasses

import pytest

from experiments.pointnav_runner import RunSpec, build_agent, episode_seed, run_episode
from pointnav_env.conventions import difficulty_of
from pointnav_env.env import IndoPointNavEnv
from pointnav_env.episodes import PointNavEpisode

NOISY = {"actuation_noise": 1.0, "odometry_noise": 1.0,
         "sensors": ("pose", "pointgoal_with_gps_compass", "local_map")}


@pytest.fixture(scope="module")
def episodes(walled_room_path):
    env = IndoPointNavEnv(scenes=[str(walled_room_path)], sensors=("pose",))
    sid = env._source.scene_ids[0]
    out = []
    for i, (start, goal) in enumerate([((4.0, 2.0), (8.0, 2.0)), ((3.0, 1.5), (5.0, 3.0))]):
        g = env.sim.load_scene(sid).navmap.geodesic_distance(start, goal)
        out.append(PointNavEpisode(f"e{i}", sid, (*start, 0.0), 0.0, (*goal, 0.0), g,
                                   difficulty_of(g)))
    env.close()
    return out


def _play(episodes, order, seed=0):
    env = IndoPointNavEnv(episodes=list(episodes), **NOISY)
    agent = build_agent("oracle", RunSpec({}, {}, seed, 200))
    recs = {episodes[i].episode_id: run_episode(env, agent, episodes[i], 200, seed=seed)
            for i in order}
    env.close()
    keep = ("success", "spl", "steps", "distance_to_goal", "path_length", "odometry_error")
    return {k: {m: r[m] for m in keep} for k, r in recs.items()}


def test_a_noisy_record_does_not_depend_on_the_order_episodes_are_played(episodes):
    first, second = _play(episodes, [0, 1]), _play(episodes, [1, 0])
    assert first == second
    assert first["e0"]["odometry_error"] > 0  # the noise is on: the check is not vacuous


def test_the_seed_changes_the_noise_and_ids_do_not(episodes):
    ep = episodes[0]
    renamed = dataclasses.replace(ep, episode_id="another-file-id")
    assert episode_seed(0, ep) == episode_seed(0, renamed)
    assert episode_seed(0, ep) != episode_seed(1, ep)
    assert episode_seed(0, ep) != episode_seed(0, episodes[1])
    assert _play(episodes, [0], seed=0)["e0"] != _play(episodes, [0], seed=1)["e0"]
