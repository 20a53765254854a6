"""experiments.compare_runs: pairs episodes across run folders and tests the difference."""

from __future__ import annotations

import json

import pytest

from experiments.compare_runs import compare, main


def _run(folder, successes, pose=0.1):
    folder.mkdir()
    with (folder / "episodes_oracle.jsonl").open("w") as f:
        for i, s in enumerate(successes):
            f.write(json.dumps({"agent": "oracle", "scene_id": f"house/{i % 3}",
                                "episode_id": str(i),
                                "difficulty": ("easy", "medium", "hard")[i % 3], "success": s,
                                "spl": 0.5 * s, "agent_pose_error": pose * (i + 1),
                                "error": None}) + "\n")
    return folder


def test_paired_counts_and_the_exact_mcnemar_p(tmp_path):
    a = _run(tmp_path / "a", [1, 1, 1, 0, 0, 0, 1, 1, 1])
    b = _run(tmp_path / "b", [1, 1, 1, 1, 1, 1, 1, 1, 0], pose=0.2)
    first, second = compare([a, b])
    assert first["success"] == pytest.approx(6 / 9) and second["success"] == pytest.approx(8 / 9)
    assert (second["wins"], second["losses"]) == (3, 1)
    # exact two-sided binomial on 4 discordant episodes, 3 vs 1: 2 * (1 + 4) / 16
    assert second["mcnemar_p"] == pytest.approx(0.625)
    assert second["pose_error_median_m"] == pytest.approx(1.0)     # 0.2 x median(1..9)
    assert second["success_hard"] == pytest.approx(2 / 3)
    main([str(a), str(b), "--out", str(tmp_path / "cmp")])
    assert "| - | b | 9 | 0.89 |" in (tmp_path / "cmp.md").read_text()
    assert second["identical"] == 5 and first["identical"] == 9  # equal success, steps, SPL


def test_every_shared_agent_with_its_time(tmp_path):
    a = _run(tmp_path / "a", [1, 0, 1])
    b = _run(tmp_path / "b", [1, 0, 1])
    for folder, wall in ((a, 2.0), (b, 0.5)):
        with (folder / "episodes_follower.jsonl").open("w") as f:
            for i in range(3):
                f.write(json.dumps({"agent": "follower", "scene_id": f"house/{i % 3}",
                                    "episode_id": str(i), "difficulty": "easy", "success": 1,
                                    "spl": 1.0, "steps": 9, "wall_seconds": wall,
                                    "error": None}) + "\n")
    main([str(a), str(b), "--agent", "all", "--out", str(tmp_path / "all")])
    rows = json.loads((tmp_path / "all.json").read_text())["rows"]
    assert [(r["agent"], r["run"][-1]) for r in rows] == [("follower", "a"), ("follower", "b"),
                                                          ("oracle", "a"), ("oracle", "b")]
    assert rows[0]["wall_s"] == 6.0 and rows[1]["wall_s"] == 1.5 and rows[1]["identical"] == 3


def test_runs_without_shared_episodes_or_folders_are_named(tmp_path):
    a = _run(tmp_path / "a", [1, 0])
    (tmp_path / "b").mkdir()
    with pytest.raises(ValueError, match="episodes_"):
        compare([a, tmp_path / "b"])
    with pytest.raises(SystemExit):
        main([str(a), str(tmp_path / "missing")])
