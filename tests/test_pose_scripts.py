"""The pose scripts end to end on tiny settings: experiments.train_pose records, trains,
resumes and writes a loadable network; experiments.bench_pose's table agrees with its own
saved trajectories."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agents.learned_pose import load_pose_net


@pytest.mark.slow
def test_train_pose_records_trains_and_resumes(tmp_path, capsys):
    from experiments.train_pose import main

    args = ["--walks", "3", "--steps", "15", "--num-scenes", "2", "--epochs", "2",
            "--holdout-scenes", "1", "--draws", "1", "--threads", "1", "--out", str(tmp_path)]
    assert main(args) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert [h["epoch"] for h in report["history"]] == [1, 2]
    held = report["heldout"]
    assert held["pairs"] > 0 and held["odometry_step_translation_mm"] > 0
    net, meta = load_pose_net(tmp_path / "best.pt")
    assert meta["epoch"] == report["best_epoch"]
    assert len(list((tmp_path / "walks").glob("walk_*.npz"))) == 3
    capsys.readouterr()
    assert main(args) == 0                                 # everything on disk: resumes
    assert "resumed from" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main([*args[:-2], "--walks", "1"])                 # refused: needs 2 walks


@pytest.mark.slow
def test_bench_pose_rows_match_its_trajectories(tmp_path):
    from experiments.bench_pose import main

    out = tmp_path / "bench"
    assert main(["--trajectories", "2", "--steps", "12", "--num-scenes", "2",
                 "--estimators", "odometry,depth,depth+submap", "--variants",
                 "same=depth+submap:submap_keyframes=60", "--out", str(out)]) == 0
    rows = {r["estimator"]: r for r in json.loads((out / "bench_pose.json").read_text())["rows"]}
    assert set(rows) == {"odometry", "depth", "depth+submap", "same"}
    # a variant with the estimator's own rules is the estimator, step for step
    assert rows["same"]["drift_100_median_m"] == rows["depth+submap"]["drift_100_median_m"]
    runs = json.loads((out / "trajectories.json").read_text())["runs"]
    final = [math.hypot(*(np.array(r["poses"]["odometry"][-1][:2])
                          - np.array(r["poses"]["true"][-1][:2]))) for r in runs]
    assert rows["odometry"]["drift_100_median_m"] == pytest.approx(float(np.median(final)),
                                                                   abs=1e-4)
    assert (out / "drift.png").stat().st_size > 1000
    with pytest.raises(SystemExit):
        main(["--estimators", "odometry,gps", "--out", str(out)])
    from experiments.bench_pose import PoseBenchConfig

    with pytest.raises(ValueError, match="unknown setting 'gate'"):
        PoseBenchConfig(variants="g=depth+submap:gate=4").names()
    with pytest.raises(ValueError, match="NAME=ESTIMATOR"):
        PoseBenchConfig(variants="g=learned:gate_sigma=4").names()
    with pytest.raises(SystemExit):
        main(["--variants", "g=depth+submap:gate=4", "--out", str(out)])
