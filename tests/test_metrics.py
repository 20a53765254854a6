"""Layout metrics against independent hand computations on hand-made maps."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from indolayout.metrics import LayoutMetrics, average_precision, boundary_band


def _maps():
    t = np.zeros((16, 16), np.int64)
    t[2:10, 2:10] = 2  # free square
    t[4:6, 4:8] = 1  # occupied bar inside it
    p = t.copy()
    p[2:4, 2:10] = 0  # missed two rows of free
    p[12:14, 12:14] = 1  # a false occupied patch
    return p, t


def test_iou_and_f1_match_hand_counts():
    p, t = _maps()
    m = LayoutMetrics()
    m.update(p, t)
    r = m.compute()
    # occupied: TP 8 (the bar), FP 4 (false patch), FN 0
    assert r["iou_occupied"] == pytest.approx(8 / 12)
    assert r["f1_occupied"] == pytest.approx(16 / 20)
    # free: truth 64 - 8 = 56 cells; prediction misses 16 of them
    assert r["iou_free"] == pytest.approx(40 / 56)
    assert r["iou_mean"] == pytest.approx((8 / 12 + 40 / 56) / 2)


def test_accumulation_is_over_cells_not_a_mean_of_images():
    p, t = _maps()
    m = LayoutMetrics()
    m.update(p, t)
    m.update(t, t)  # a perfect second sample
    assert m.compute()["iou_occupied"] == pytest.approx(16 / 20)


def test_average_precision_matches_sorted_computation():
    rng = np.random.default_rng(0)
    scores = rng.random(5000)
    labels = rng.random(5000) < scores  # informative scores
    order = np.argsort(-scores)
    tp = np.cumsum(labels[order])
    precision = tp / np.arange(1, len(order) + 1)
    exact = float((precision * labels[order]).sum() / labels.sum())
    pos = np.bincount((scores[labels] * 1000).astype(int), minlength=1000)
    neg = np.bincount((scores[~labels] * 1000).astype(int), minlength=1000)
    assert average_precision(pos, neg) == pytest.approx(exact, abs=0.005)
    assert average_precision(np.r_[np.zeros(999), 10], np.r_[10, np.zeros(999)]) == pytest.approx(
        1.0
    )


def test_ap_reported_with_probabilities():
    p, t = _maps()
    probs = np.stack([(t == c).astype(float) * 0.9 + 0.05 for c in range(3)])[None]
    m = LayoutMetrics()
    m.update(p[None], t[None], probs)
    r = m.compute()
    assert r["ap_occupied"] == pytest.approx(1.0) and r["ap_free"] == pytest.approx(1.0)


def test_boundary_band_and_boundary_iou():
    sq = np.zeros((20, 20), bool)
    sq[5:15, 5:15] = True
    band = boundary_band(sq, 2)
    expected = sq & ~ndimage.binary_erosion(sq, np.ones((3, 3)), iterations=2)
    np.testing.assert_array_equal(band, expected)
    assert band.sum() == 100 - 36
    t = np.where(sq, 1, 0)
    shifted = np.roll(t, 1, axis=1)
    m = LayoutMetrics(boundary_d=2)
    m.update(shifted, t)
    r = m.compute()
    bp, bt = boundary_band(shifted == 1, 2), boundary_band(t == 1, 2)
    assert r["boundary_iou_occupied"] == pytest.approx((bp & bt).sum() / (bp | bt).sum())
    assert r["boundary_iou_occupied"] < r["iou_occupied"]  # boundaries punish the shift more


def test_ssim_perfect_and_empty_split():
    p, t = _maps()
    m = LayoutMetrics()
    m.update(t, t)
    assert m.compute()["ssim"] == pytest.approx(1.0)
    m.update(p, t)
    assert m.compute()["ssim"] < 1.0
    with pytest.raises(ValueError, match="empty"):
        LayoutMetrics().compute()
    with pytest.raises(ValueError, match="shape"):
        LayoutMetrics().update(p[:4], t)


def test_near_wall_recall_counts_only_cells_within_the_radius():
    from indolayout.metrics import NearWallRecall, near_camera_mask

    mask = near_camera_mask(1.0)
    # the camera is at the bottom-centre: cell (127, 64)'s centre is 0.0125 m ahead and
    # 0.0125 m right of it; row 127 - 40 = 87 is 1.0125 m ahead (outside), row 88 inside
    assert mask[127, 64] and mask[127, 63] and mask[88, 64] and not mask[87, 64]
    assert not mask[127, 0] and not mask[0, 64]
    # 1 m disk of 0.025 m cells, half of it in front: about pi / 2 / 0.025^2 cells
    assert abs(mask.sum() - np.pi / 2 / 0.025**2) < 40
    target = np.full((1, 128, 128), 2, np.int64)
    target[0, 100, 50:80] = 1  # a wall 0.69 m ahead: 30 cells, all inside the disk
    target[0, 10, :] = 1  # a far wall: never counted
    pred = np.full_like(target, 2)
    pred[0, 100, 50:60] = 1  # 10 of the 30 near cells found
    pred[0, 10, :] = 1
    m = NearWallRecall()
    m.update(pred, target)
    out = m.compute()
    assert out["near_wall_cells"] == 30 and out["near_wall_recall"] == pytest.approx(10 / 30)
    assert np.isnan(NearWallRecall().compute()["near_wall_recall"])


def test_frame_counts_pool_to_the_table_miou_and_pair_frame_for_frame():
    from indolayout.metrics import LayoutMetrics, paired_miou_bootstrap, pooled_miou

    rng = np.random.default_rng(0)
    truth = rng.integers(0, 3, (12, 16, 16))
    good = np.where(rng.random(truth.shape) < 0.8, truth, rng.integers(0, 3, truth.shape))
    bad = np.where(rng.random(truth.shape) < 0.5, truth, rng.integers(0, 3, truth.shape))
    m = LayoutMetrics()
    m.update(good[:5], truth[:5])
    m.update(good[5:], truth[5:])
    counts = m.frame_counts()
    assert counts.shape == (12, 2, 3)
    # by hand: frame 3, occupied: TP, FP, FN
    p, t = good[3] == 1, truth[3] == 1
    assert counts[3, 0].tolist() == [(p & t).sum(), (p & ~t).sum(), (~p & t).sum()]
    assert abs(pooled_miou(counts) - m.compute()["iou_mean"]) < 1e-12
    mb = LayoutMetrics()
    mb.update(bad, truth)
    res = paired_miou_bootstrap(counts, mb.frame_counts(), n_boot=500)
    assert res["lo"] <= res["diff"] <= res["hi"] and res["lo"] > 0 and res["p_value"] < 0.01
    same = paired_miou_bootstrap(counts, counts, n_boot=50)
    assert same["diff"] == same["lo"] == same["hi"] == 0 and same["p_value"] == 1.0
    with pytest.raises(ValueError, match="same frames"):
        paired_miou_bootstrap(counts, counts[:5])
