"""`python -m experiments.mapping`: scores on hand-made maps and a run on the toy dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments import mapping


def test_map_scores_match_hand_counts():
    # one hand-counted row, tiled to 8 x 12 (ratios unchanged; SSIM needs 7 x 7)
    truth = np.tile(np.array([[1, 1, 2, 2, 0, 0]]), (8, 2))
    pred = np.tile(np.array([[1, 2, 2, 2, 2, 0]]), (8, 2))
    s = mapping.map_scores(pred, truth)
    assert s["iou_occupied"] == pytest.approx(1 / 2)      # {0} / {0, 1}
    assert s["iou_free"] == pytest.approx(2 / 4)          # {2, 3} / {1, 2, 3, 4}
    assert s["iou_explored"] == pytest.approx(4 / 5)
    assert s["f1_occupied"] == pytest.approx(2 * 1 / (2 * 1 + 0 + 1))   # TP 1, FN 1


def test_map_classes_use_the_agents_obstacle_rule():
    """Occupied only where the planner sees an obstacle (both channels above 0.6), free
    where explored otherwise: a cell the planner treats as free is never drawn occupied."""
    g = np.array([[[0.9, 0.4, 0.9, 0.55, 0.9]], [[0.9, 0.9, 0.3, 0.9, 0.55]]], np.float32)
    assert mapping.map_classes(g).tolist() == [[1, 2, 0, 2, 0]]
    from agents.global_map import obstacle_mask
    rng = np.random.default_rng(0)
    g = rng.random((2, 30, 30)).astype(np.float32)
    np.testing.assert_array_equal(mapping.map_classes(g) == 1, obstacle_mask(g, 0.6))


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


def test_the_reference_map_matches_the_toy_geometry_worked_out_by_hand(toy_layout_root):
    """The registered reference of one toy house against its geometry: frame k stands at
    x = 0.1 k m facing +x with free space ``reach_k`` rows (0.025 m) ahead and an occupied
    strip on local columns 0-15, i.e. 1.2-1.6 m to the left (+y)."""
    from agents.global_map import GlobalMapConfig, global_grid
    from agents.mappers import make_mapper
    from indolayout.data.dataset import IndoSceneDataset

    ds = IndoSceneDataset(toy_layout_root, "main/val", with_depth=True)
    house = list(range(len(ds.houses[0].frames)))
    cfg = GlobalMapConfig()
    pred, truth, traj = mapping.map_house(make_mapper("oracle"), ds, house, cfg)
    np.testing.assert_allclose(traj[:, 0], 0.1 * np.arange(len(house)), atol=1e-9)
    h = 0  # the first house: reach_k = 40 + 8 * (k % 8) rows
    reach_m = np.array([0.1 * k + 0.025 * (40 + 8 * ((k + h) % 8)) for k in range(len(house))])
    grid = global_grid(cfg)
    rows, cols = np.nonzero(truth)
    xy = grid.cell_to_world(np.stack([rows, cols], -1))
    occ, free = truth[rows, cols] == 1, truth[rows, cols] == 2
    cell = cfg.resolution
    # every explored cell lies in the swept footprint: ahead of the start, within the
    # farthest reach, within the local map's half-width (1.6 m)
    assert xy[:, 0].min() > -cell and xy[:, 0].max() < reach_m.max() + cell
    assert np.abs(xy[:, 1]).max() < 1.6 + cell
    # occupied exactly on the strip, free elsewhere (one cell of resampling either side)
    assert np.all((xy[occ, 1] > 1.2 - cell) & (xy[occ, 1] < 1.6 + cell))
    assert np.all(xy[free, 1] < 1.2 + cell)
    inner = (xy[:, 1] > 1.25 + cell) & (xy[:, 1] < 1.55 - cell) & (xy[:, 0] > cell) \
        & (xy[:, 0] < reach_m.max() - 2 * cell)
    assert inner.sum() > 50 and np.all(occ[inner])
    # and the oracle mapper reproduces the reference, cell for cell
    np.testing.assert_array_equal(pred, truth)
