"""`python -m experiments.pointnav`: a smoke run, resuming, bad input, the summary table."""

from __future__ import annotations

import json

import pytest

from experiments import pointnav
from experiments.pointnav_summary import summarize


def test_smoke_one_episode_per_difficulty_then_resume(tmp_path):
    out = tmp_path / "pn"
    args = ["--mapper", "oracle", "--episodes-per-difficulty", "1", "--num-scenes", "2",
            "--max-steps", "120", "--out", str(out), "--video", "1"]
    assert pointnav.main(args) == 0
    for f in ("pointnav.md", "pointnav.csv", "pointnav.json", "config.json", "episodes.json.gz",
              "episodes_oracle.jsonl", "episodes_follower.jsonl"):
        assert (out / f).exists(), f
    recs = [json.loads(x) for x in (out / "episodes_oracle.jsonl").read_text().splitlines()]
    assert sorted(r["difficulty"] for r in recs) == ["easy", "hard", "medium"]
    assert all(r["error"] is None and r["steps"] <= 120 for r in recs)
    follower = [json.loads(x) for x in (out / "episodes_follower.jsonl").read_text().splitlines()]
    assert all(r["success"] == 1.0 for r in follower if r["difficulty"] != "hard")
    assert len(list((out / "videos").glob("*.gif"))) == 2  # 1 episode x (follower, oracle)
    rows = json.loads((out / "pointnav.json").read_text())["rows"]
    assert {r["difficulty"] for r in rows} == {"easy", "medium", "hard", "overall"}
    # rerunning skips what is recorded: nothing is appended
    assert pointnav.main(args) == 0
    assert len((out / "episodes_oracle.jsonl").read_text().splitlines()) == 3
    # a record made with other weights or settings (another fingerprint) is run again
    lines = (out / "episodes_oracle.jsonl").read_text().splitlines()
    stale = json.loads(lines[0])
    stale["fingerprint"], stale["steps"] = "other-weights", -1
    crashed = {**json.loads(lines[1]), "error": "ImportError: a crash", "steps": -1}
    (out / "episodes_oracle.jsonl").write_text(
        "\n".join([json.dumps(stale), json.dumps(crashed)] + lines[2:]) + "\n")
    assert pointnav.main(args) == 0
    again = [json.loads(x) for x in (out / "episodes_oracle.jsonl").read_text().splitlines()]
    assert len(again) == 3 and len({r["fingerprint"] for r in again}) == 1
    assert all(r["error"] is None for r in again)
    assert sorted(r["episode_id"] for r in again) == sorted(r["episode_id"] for r in recs)
    assert all(r["steps"] >= 0 for r in again)


def test_fingerprint_follows_weights_and_settings(tmp_path):
    from experiments.pointnav_runner import RunSpec, agent_fingerprint

    a, b = tmp_path / "a.pt", tmp_path / "b.pt"
    a.write_bytes(b"weights a")
    b.write_bytes(b"weights b")
    spec = RunSpec({"split": "val", "actuation_noise": 0.0}, {"indolayout": str(a)}, 0, 500)
    base = agent_fingerprint("indolayout", spec)
    assert agent_fingerprint("indolayout", spec) == base  # deterministic
    assert agent_fingerprint("indolayout", RunSpec(spec.env_kwargs, {"indolayout": str(b)},
                                                   0, 500)) != base
    assert agent_fingerprint("indolayout", RunSpec({"split": "val", "actuation_noise": 1.0},
                                                   spec.checkpoints, 0, 500)) != base
    nav = RunSpec(spec.env_kwargs, spec.checkpoints, 0, 500, navigator={"stuck_collisions": 9})
    assert agent_fingerprint("indolayout", nav) != base
    # the follower has no navigator: its records survive a navigator change
    assert agent_fingerprint("follower", nav) == agent_fingerprint("follower", spec)


def test_a_failing_episode_is_recorded_with_its_reason(tmp_path):
    from dataclasses import replace

    from experiments.pointnav_runner import RunSpec, run_tasks
    from pointnav_env.episodes import generate_split_episodes

    good = generate_split_episodes("val", 1, num_scenes=1, progress=False)[0]
    bad = replace(good, episode_id="bad", goal_position=(500.0, 500.0, 0.0))
    spec = RunSpec({"split": "val", "episodes": [good, bad], "sensors": ["local_map", "pose",
                    "pointgoal_with_gps_compass", "rgb"]}, {}, 0, 30)
    recs = {r["episode_id"]: r for r in run_tasks([("oracle", bad.to_dict(), False),
                                                   ("oracle", good.to_dict(), False)], spec, 1)}
    assert "unreachable" in recs["bad"]["error"] and recs["bad"]["success"] == 0.0
    assert recs[good.episode_id]["error"] is None  # the run went on
    assert recs[good.episode_id]["agent_pose_error"] < 1e-4  # noise-free: its pose is exact


def test_unknown_mapper_is_an_error(tmp_path, capsys):
    assert pointnav.main(["--mapper", "sonar", "--out", str(tmp_path)]) == 2
    assert "valid mappers" in capsys.readouterr().err


def test_summary_matches_hand_computation():
    recs = [
        {"agent": "oracle", "difficulty": "easy", "success": 1.0, "spl": 0.8, "soft_spl": 0.7,
         "steps": 40, "error": None, "agent_ms_median": 2.0},
        {"agent": "oracle", "difficulty": "easy", "success": 0.0, "spl": 0.0, "soft_spl": 0.2,
         "steps": 500, "error": None, "agent_ms_median": 4.0},
        {"agent": "oracle", "difficulty": "hard", "success": 0.0, "spl": 0.0, "soft_spl": 0.0,
         "steps": 0, "error": "ValueError: unreachable"},
    ]
    rows = {(r["difficulty"], r["key"]): r for r in summarize(recs)}
    easy, overall = rows[("easy", "oracle")], rows[("overall", "oracle")]
    assert easy["success"] == pytest.approx(0.5) and easy["spl"] == pytest.approx(0.4)
    assert easy["time"] == pytest.approx(270) and easy["episodes"] == 2
    assert overall["success"] == pytest.approx(1 / 3) and overall["errors"] == 1
    assert overall["time"] == pytest.approx(270)  # failed-with-error episodes have no time
    assert ("medium", "oracle") not in rows


def test_noise_and_local_goal_flags_reach_the_env_and_the_navigator():
    from experiments.pointnav_runner import RunSpec, build_agent

    cfg = pointnav.parse(["--mapper", "oracle", "--noise", "1", "--odometry-noise", "0",
                          "--local-goal-distance", "0.75"])
    assert (cfg.noise, cfg.odometry_noise, cfg.local_goal_distance) == (1.0, 0.0, 0.75)
    assert cfg.out.endswith("oracle_noise1_odometry0_lgd0.75")
    same = pointnav.parse(["--mapper", "oracle", "--noise", "0.5"])
    assert same.odometry_noise == 0.5 and same.out.endswith("oracle_noise0.5")
    nav = build_agent("oracle", RunSpec({}, {}, 0, 10, navigator={"local_goal_distance": 0.75}))
    assert nav.config.local_goal_distance == 0.75
    with pytest.raises(ValueError, match="unknown setting 'no_such_option'.*stop_distance"):
        build_agent("oracle", RunSpec({}, {}, 0, 10, navigator={"no_such_option": 1}))
    nav = build_agent("oracle", RunSpec({}, {}, 0, 10, navigator={
        "plan.clearance_weight": "2.5", "map.aggregation": "max", "measure_mapper": "false"}))
    assert nav.config.plan.clearance_weight == 2.5 and nav.config.map.aggregation == "max"
    assert nav.config.measure_mapper is False
    with pytest.raises(ValueError, match="nested settings: map, plan"):
        build_agent("oracle", RunSpec({}, {}, 0, 10, navigator={"nope.x": 1}))


def test_the_full_comparison_leaves_out_mappers_without_weights(monkeypatch):
    from experiments import pointnav as pn

    monkeypatch.setattr(pn, "read_manifest", lambda: {"indolayout": {}, "ans": {}})
    mappers, left_out = pn.full_comparison_mappers([])
    assert "indolayout" in mappers and "oracle" in mappers and "depth" in mappers
    assert "occant" in left_out and "occant" not in mappers
    mappers, left_out = pn.full_comparison_mappers(["occant=runs/x/best.pt"])
    assert "occant" in mappers and "occant" not in left_out
    assert mappers.index("oracle") < mappers.index("ans") < mappers.index("indolayout")


def test_simulated_mappers_fingerprint_their_error_model(tmp_path, monkeypatch):
    """A refitted error model (another file) gives sim_<mapper> agents a new fingerprint, so
    their old records are played again; the map-PPO policy's file counts the same way."""
    import agents.map_errors as me
    from experiments.pointnav_runner import RunSpec, agent_fingerprint, agent_weights

    spec = RunSpec({"split": "train"}, {}, 0, 500)
    before = agent_fingerprint("sim_indolayout", spec)
    (tmp_path / "map_errors_indolayout.json").write_text("{}")
    monkeypatch.setattr(me, "WEIGHTS_DIR", tmp_path)
    assert agent_fingerprint("sim_indolayout", spec) != before
    policy = tmp_path / "p.pt"
    policy.write_bytes(b"policy")
    assert agent_weights("oracle@map_ppo", {"map_ppo": str(policy)})["map_ppo"]
