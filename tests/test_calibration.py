"""Expected calibration error against cases with a known answer."""

from __future__ import annotations

import numpy as np
import pytest

from indolayout.calibration import Calibration


def _probs(p_occ: np.ndarray) -> np.ndarray:
    """(N, 3, H, W) with p(occupied) = p_occ, p(free) = 1 - p_occ, p(unknown) = 0."""
    return np.stack([np.zeros_like(p_occ), p_occ, 1 - p_occ], axis=1)


def test_labels_drawn_from_the_probabilities_are_calibrated():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 1, (8, 64, 64))
    labels = np.where(rng.uniform(size=p.shape) < p, 1, 2)
    cal = Calibration(bins=10)
    cal.update(_probs(p), labels)
    assert cal.ece("occupied") < 0.01 and cal.ece("free") < 0.01


def test_an_overconfident_mapper_is_off_by_its_overconfidence():
    """p(occupied) = 0.95 everywhere, while half the cells are occupied: ECE = 0.45."""
    rng = np.random.default_rng(1)
    labels = np.where(rng.uniform(size=(4, 32, 32)) < 0.5, 1, 2)
    cal = Calibration()
    cal.update(_probs(np.full(labels.shape, 0.95)), labels)
    assert cal.ece("occupied") == pytest.approx(0.45, abs=0.02)
    assert cal.ece("free") == pytest.approx(0.45, abs=0.02)  # p(free) = 0.05, true 0.5
    conf, freq, n = cal.reliability("occupied")
    assert n.sum() == labels.size and np.nanmax(conf) == pytest.approx(0.95)


def test_mask_and_bad_input():
    cal = Calibration()
    labels = np.ones((1, 4, 4), int)
    mask = np.zeros((1, 4, 4), bool)
    mask[0, 0, 0] = True
    cal.update(_probs(np.full((1, 4, 4), 0.5)), labels, mask)
    assert cal.count["occupied"].sum() == 1
    with pytest.raises(ValueError, match=r"\(N, 3, H, W\)"):
        cal.update(np.zeros((1, 2, 4, 4)), labels)
    with pytest.raises(ValueError, match="no cells were counted"):
        Calibration().ece("free")
