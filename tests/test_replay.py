"""The replay tool: one episode replayed with a per-step log whose rows match the episode."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from experiments.replay import COLUMNS, find_episode, main
from pointnav_env.conventions import difficulty_of
from pointnav_env.env import IndoPointNavEnv
from pointnav_env.episodes import PointNavEpisode, save_episodes


@pytest.fixture(scope="module")
def episode_file(walled_room_path, tmp_path_factory):
    env = IndoPointNavEnv(scenes=[str(walled_room_path)], sensors=("pose",))
    sid = env._source.scene_ids[0]
    start, goal = (4.0, 2.0), (8.0, 2.0)  # the wall lies between: a detour
    g = env.sim.load_scene(sid).navmap.geodesic_distance(start, goal)
    env.close()
    ep = PointNavEpisode("detour", sid, (*start, 0.0), 0.0, (*goal, 0.0), g, difficulty_of(g))
    path = tmp_path_factory.mktemp("episodes") / "eps.json.gz"
    save_episodes(path, [ep])
    return path


def test_replay_writes_a_step_log_that_matches_the_episode(episode_file, tmp_path, capsys):
    out = tmp_path / "replay"
    assert main(["--episodes", str(episode_file), "--id", "detour", "--mapper", "oracle",
                 "--out", str(out), "--no-video"]) == 0
    rows = list(csv.DictReader((out / "steps.csv").open()))
    rec = json.loads((out / "episode.json").read_text())["record"]
    assert list(rows[0]) == COLUMNS
    assert len(rows) == rec["steps"] and rec["success"] == 1.0
    assert rows[-1]["action"] == "STOP" and [r["action"] for r in rows[:3]] == ["TURN_LEFT"] * 3
    assert float(rows[-1]["distance_to_goal"]) < 0.2
    assert float(rows[0]["distance_to_goal"]) == pytest.approx(rec["geodesic_distance"], abs=0.05)
    # the true pose starts at the start frame's origin and advances 0.25 m per free step
    assert (float(rows[0]["x"]), float(rows[0]["y"])) == pytest.approx((0.0, 0.0), abs=1e-6)
    xy = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    moved = np.hypot(*np.diff(xy, axis=0).T)
    fwd = np.array([r["action"] == "MOVE_FORWARD" for r in rows[:-1]])
    hit = np.array([r["hit"] == "1" for r in rows[:-1]])
    assert np.allclose(moved[fwd & ~hit], 0.25, atol=1e-6) and np.all(moved[~fwd] < 1e-9)
    assert np.all(moved[hit] < 0.25 - 1e-6)
    assert sum(r["hit"] == "1" for r in rows) == rec["collisions"]
    # the navigator flags a collision on the decision after a forward step that moved < 0.7 x
    flagged = np.array([r["collided"] == "1" for r in rows[1:]])
    np.testing.assert_array_equal(flagged, fwd & (moved < 0.7 * 0.25))
    assert "per-step log" in capsys.readouterr().out


def test_replay_names_a_missing_episode(episode_file):
    with pytest.raises(ValueError, match="no episode with id '7'.*detour"):
        find_episode(episode_file, "7")
    assert main(["--episodes", str(episode_file), "--id", "7"]) == 2


@pytest.mark.slow
def test_a_noisy_replay_uses_its_pose_estimator_and_repeats_itself(episode_file, tmp_path):
    """The pose estimator is a flag of its own (a --nav pose_estimator=... was overridden
    by the default before, so noisy replays silently used the raw odometry)."""
    args = ["--episodes", str(episode_file), "--id", "detour", "--mapper", "oracle",
            "--noise", "1.0", "--no-video"]
    assert main([*args, "--pose-estimator", "depth+submap", "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--pose-estimator", "depth+submap", "--out", str(tmp_path / "b")]) == 0
    assert main([*args, "--out", str(tmp_path / "c")]) == 0
    rows = {k: list(csv.DictReader((tmp_path / k / "steps.csv").open())) for k in "abc"}
    assert rows["a"] == rows["b"]
    est = [(r["est_x"], r["est_y"]) for r in rows["a"]]
    assert est != [(r["est_x"], r["est_y"]) for r in rows["c"]]  # the estimator is used
    with pytest.raises(SystemExit):
        main([*args, "--nav", "pose_estimator=depth"])
