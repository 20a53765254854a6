"""The PPO commands' training clock: it survives interruptions without double counting."""

from __future__ import annotations

import json
import time

import pytest

from experiments.ppo_common import TrainingClock, timing


def test_clock_accumulates_over_runs_and_saves_with_checkpoints(tmp_path):
    first = TrainingClock(tmp_path)
    assert first.total == 0.0
    first.start()
    time.sleep(0.05)
    first.save(100)                       # a checkpoint mid-run
    saved = json.loads((tmp_path / "clock.json").read_text())
    assert saved["timesteps"] == 100 and saved["seconds"] >= 0.0
    time.sleep(0.05)
    first.stop(200)
    run1 = first.total
    assert run1 >= 0.1 and first.run_seconds == pytest.approx(run1)
    second = TrainingClock(tmp_path)      # a resumed run starts from what was saved
    assert second.total == pytest.approx(round(run1, 1))
    second.start()
    time.sleep(0.05)
    second.stop(300)
    assert second.total == pytest.approx(round(run1, 1) + second.run_seconds)
    assert timing(second, 300)["steps_per_second"] == pytest.approx(300 / second.total, rel=0.02)


def test_clock_falls_back_to_an_older_summary(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps({"train_seconds": 937.3}))
    assert TrainingClock(tmp_path).total == 937.3
    assert timing(TrainingClock(tmp_path), 1_000_000)["steps_per_second"] == pytest.approx(
        1066.9, abs=0.1
    )
