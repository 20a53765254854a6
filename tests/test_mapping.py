"""`python -m experiments.mapping`: scores on hand-made maps and a run on the toy dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments import mapping


def test_map_scores_match_hand_counts():
    truth = np.array([[1, 1, 2, 2, 0, 0]])
    pred = np.array([[1, 2, 2, 2, 2, 0]])
    s = mapping.map_scores(pred, truth)
    assert s["iou_occupied"] == pytest.approx(1 / 2)      # {0} / {0, 1}
    assert s["iou_free"] == pytest.approx(2 / 4)          # {2, 3} / {1, 2, 3, 4}
    assert s["iou_explored"] == pytest.approx(4 / 5)


def test_map_classes_thresholds():
    g = np.array([[[0.9, 0.4, 0.9]], [[0.9, 0.9, 0.3]]], np.float32)  # (2, 1, 3)
    assert mapping.map_classes(g).tolist() == [[1, 2, 0]]


def test_mapping_cli_on_the_toy_dataset(toy_layout_root, tmp_path):
    out = tmp_path / "m"
    assert mapping.main(["--mapper", "oracle", "--mapper", "depth", "--data", str(toy_layout_root),
                         "--houses", "1", "--frames", "4", "--out", str(out)]) == 0
    rows = json.loads((out / "mapping.json").read_text())["rows"]
    oracle = next(r for r in rows if r["mapper"] == "oracle" and r["house"] == "mean")
    assert oracle["iou_mean"] == pytest.approx(1.0)  # the reference is the oracle's own labels
    depth = next(r for r in rows if r["mapper"] == "depth" and r["house"] == "mean")
    assert depth["iou_mean"] < 1.0
    assert len(list(out.glob("*.png"))) == 2
