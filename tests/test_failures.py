"""The kinds of layout error of indolayout.failures on hand-drawn maps, and the
experiments.failures command on the toy dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pointnav_env.conventions import FREE, OCCUPIED


def _blank() -> np.ndarray:
    return np.full((128, 128), FREE, np.int64)


def test_a_prediction_that_closes_a_passage_is_a_merge():
    from indolayout.failures import frame_errors

    truth = _blank()
    truth[40:60, 20:40] = OCCUPIED
    truth[40:60, 52:72] = OCCUPIED     # 12 cells = 0.3 m apart: the agent (0.2 m) passes
    pred = _blank()
    pred[40:60, 20:72] = OCCUPIED
    e = frame_errors(pred, truth)
    assert (e.merged, e.hallucinated, e.missed_thin, e.missed_wall) == (1, 0, 0, 0)
    assert e.iou_occupied == np.float64(800 / 1040)
    narrow = _blank()
    narrow[40:60, 20:40] = OCCUPIED
    narrow[40:60, 46:66] = OCCUPIED    # 6 cells = 0.15 m: no passage to close
    closed = _blank()
    closed[40:60, 20:66] = OCCUPIED
    assert frame_errors(closed, narrow).merged == 0


def test_hallucinated_and_missed_objects_are_told_apart_by_size_and_distance():
    from indolayout.failures import frame_errors

    truth = _blank()
    truth[10:14, 10:110] = OCCUPIED    # a thin strip (4 cells, 0.1 m): a door leaf
    truth[80:100, 80:120] = OCCUPIED   # a thick block: a wall or cupboard
    pred = _blank()
    pred[10:14, 10:110] = OCCUPIED     # the strip found
    pred[100:110, 20:30] = OCCUPIED    # 100 cells far from any truth: hallucinated
    pred[127, 0:3] = OCCUPIED          # 3 cells: a speck, not an object
    e = frame_errors(pred, truth)
    assert (e.merged, e.hallucinated, e.missed_thin, e.missed_wall) == (0, 1, 0, 1)
    assert e.kinds() == ["hallucinated", "missed_wall"]
    only_block = truth.copy()
    only_block[10:14] = FREE
    e = frame_errors(only_block, truth)
    assert (e.missed_thin, e.missed_wall, e.hallucinated) == (1, 0, 0)
    # a boundary within the tolerance (2 cells) counts as found
    shifted = np.roll(truth, 2, axis=1)
    assert frame_errors(shifted, truth).kinds() == []


def test_failures_command_counts_every_frame_of_every_model(toy_layout_root, tmp_path):
    from experiments.failures import main

    out = tmp_path / "fail"
    assert main(["--data", str(toy_layout_root), "--split", "main/val", "--max-samples", "10",
                 "--worst", "0.3", "--figure-frames", "2", "--out", str(out)]) == 0
    res = json.loads((out / "failures.json").read_text())
    assert set(res["rows"]) == {"indolayout", "ans", "occant"}
    assert all(len(v) == 10 for per in res["per_frame"].values() for v in per.values())
    ious = sorted(res["per_frame"]["indolayout"]["iou_occupied"])
    assert res["rows"]["indolayout"]["worst_iou_max"] == pytest.approx(ious[2], abs=1e-5)
    merged = np.array(res["per_frame"]["ans"]["merged"])
    assert res["rows"]["ans"]["all"]["merged"]["share"] == pytest.approx((merged > 0).mean())
    assert (out / "failures.png").stat().st_size > 1000
