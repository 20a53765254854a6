"""Trajectory statistics on hand-made paths."""

from __future__ import annotations

import json

import numpy as np
import pytest


def test_revisits_count_loops_not_straight_walks():
    from experiments.trajectory_stats import revisit_share

    line = np.stack([np.arange(100) * 0.25, np.zeros(100)], 1)
    assert revisit_share(line, 0.3, 30) == 0.0
    # 40 steps out along x and back the same way: most positions on the way back stand where
    # the agent stood at least 30 steps before (counted here by brute force)
    back = np.concatenate([line[:40], line[:40][::-1][1:]])
    n = len(back)
    expect = sum(1 for i in range(30, n) if min(abs(back[i, 0] - back[j, 0])
                                                for j in range(i - 29)) <= 0.3) / (n - 30)
    assert revisit_share(back, 0.3, 30) == pytest.approx(expect)
    assert expect > 0.5
    spin = np.zeros((80, 2))                             # turning in place
    assert revisit_share(spin, 0.3, 30) == 1.0


def test_run_stats_split_failed_episodes_and_refuse_old_records(tmp_path):
    from experiments.trajectory_stats import main, run_stats

    ok = {"agent": "a", "success": 1.0, "stopped": True, "steps": 4, "collisions": 1,
          "path_length": 1.0, "geodesic_distance": 1.0, "error": None,
          "path": [[0, 0], [0.25, 0], [0.5, 0], [0.5, 0], [1.0, 0]]}
    bad = {**ok, "success": 0.0, "stopped": False, "collisions": 2}
    (tmp_path / "episodes_a.jsonl").write_text("\n".join(json.dumps(r) for r in (ok, bad)))
    rows = run_stats(tmp_path, 0.3, 30)
    assert rows["a"]["all"]["episodes"] == 2 and rows["a"]["failed"]["episodes"] == 1
    assert rows["a"]["failed"]["timed_out"] == 1.0 and rows["a"]["all"]["timed_out"] == 0.5
    assert rows["a"]["all"]["moving"] == pytest.approx(0.75)      # 3 of 4 steps moved
    assert rows["a"]["failed"]["collisions_per_100"] == pytest.approx(50.0)
    old = {k: v for k, v in ok.items() if k != "path"}
    (tmp_path / "episodes_b.jsonl").write_text(json.dumps(old))
    assert main([str(tmp_path)]) == 2
