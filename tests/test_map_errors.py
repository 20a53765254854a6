"""Mapper error models: bins from hand geometry, counts, the smoothed fit, draws that follow
the fitted rates, correlated draws, files and their errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.map_errors import (
    CLASSES,
    N_EDGE,
    N_SIDES,
    RANGE_EDGES,
    ErrorModel,
    cell_bins,
    confusion_counts,
    error_blob_size,
    n_bins,
    shipped_error_model,
)


def _truth(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.full((128, 128), 2, np.uint8)
    t[:30] = 0
    for _ in range(6):
        r, c = rng.integers(30, 120), rng.integers(0, 120)
        t[r:r + 8, c:c + 8] = 1
    return t


def test_bins_follow_range_side_and_edges():
    t = np.full((128, 128), 2, np.uint8)
    t[60:68, 60:68] = 1
    b = cell_bins(t)
    edge, geo = b % N_EDGE, b // N_EDGE
    side, rng = geo % N_SIDES, geo // N_SIDES
    assert rng[127, 64] == 0 and rng[0, 64] == np.searchsorted(RANGE_EDGES, 3.19) - 1
    assert (side[100, 10], side[100, 64], side[100, 120]) == (0, 1, 2)  # left, ahead, right
    assert edge[60, 64] == 1 and edge[60 - 3, 64] == 1 and edge[60 - 4, 64] == 0
    assert edge[64, 64] == 0  # 4 cells inside the block
    assert edge[10, 10] == 0 and b.max() < n_bins()


def test_counts_and_fit_recover_known_rates():
    truth = np.stack([_truth(s) for s in range(6)])
    rng = np.random.default_rng(1)
    pred = truth.copy()
    occ = truth == 1
    pred[occ & (rng.random(truth.shape) < 0.3)] = 2  # 30 % of obstacles missed as free
    counts = confusion_counts(truth, pred)
    assert counts.sum() == truth.size
    assert counts[:, 1, 2].sum() / counts[:, 1].sum() == pytest.approx(0.3, abs=0.02)
    model = ErrorModel.from_counts(counts, prior=1.0)
    draws = np.stack([model.corrupt(t, rng) for t in truth])
    missed = (draws[occ] == 2).mean()
    assert missed == pytest.approx(0.3, abs=0.03)
    assert (draws[truth == 0] == 0).all() or (draws[truth == 0] == 0).mean() > 0.99
    np.testing.assert_allclose(model.confusion.sum(-1), 1.0)


def test_correlated_draws_make_error_blobs_larger():
    truth = np.stack([_truth(s) for s in range(32)])  # correlated draws: enough area for rates
    conf = np.tile(np.eye(CLASSES), (n_bins(), 1, 1))
    conf[:, 2] = [0.0, 0.2, 0.8]  # free cells hallucinated occupied 20 % of the time
    sizes = {}
    for sigma in (0.0, 4.0):
        model = ErrorModel(conf, sigma=sigma)
        rng = np.random.default_rng(0)
        draws = np.stack([model.corrupt(t, rng) for t in truth])
        cells, blobs = error_blob_size(truth, draws)
        sizes[sigma] = cells / blobs
        assert (draws[truth == 2] == 1).mean() == pytest.approx(0.2, abs=0.03)  # rates kept
    assert sizes[4.0] > 4 * sizes[0.0]


def test_draws_are_seeded_and_identity_is_exact():
    t = _truth()
    ident = ErrorModel(np.tile(np.eye(CLASSES), (n_bins(), 1, 1)))
    assert np.array_equal(ident.corrupt(t, np.random.default_rng(0)), t)
    model = ErrorModel.from_counts(confusion_counts(t, np.roll(t, 3, axis=1)), sigma=2.0)
    a = model.corrupt(t, np.random.default_rng(5))
    assert np.array_equal(a, model.corrupt(t, np.random.default_rng(5)))
    assert a.dtype == np.uint8 and set(np.unique(a)) <= {0, 1, 2}


def test_files_round_trip_and_bad_files(tmp_path):
    model = ErrorModel.from_counts(confusion_counts(_truth(), np.roll(_truth(), 2, 0)), sigma=4.0,
                                   meta={"mapper": "toy"})
    path = model.save(tmp_path / "m.json")
    back = ErrorModel.load(path)
    np.testing.assert_allclose(back.confusion, model.confusion, atol=1e-5)
    assert back.sigma == 4.0 and back.meta["mapper"] == "toy"
    with pytest.raises(FileNotFoundError, match="fit_map_errors"):
        ErrorModel.load(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ValueError, match="not a valid mapper error model"):
        ErrorModel.load(tmp_path / "bad.json")
    d = json.loads(path.read_text())
    d["range_edges"] = [0, 1, 2]
    (tmp_path / "bins.json").write_text(json.dumps(d))
    with pytest.raises(ValueError, match="bins differ"):
        ErrorModel.load(tmp_path / "bins.json")
    with pytest.raises(ValueError, match="sigma must be"):
        ErrorModel(model.confusion, sigma=-1.0)
    with pytest.raises(ValueError, match="no error model for mapper 'nope'"):
        shipped_error_model("nope")
