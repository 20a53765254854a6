"""Temperature scaling: T = 1 is the plain conversion, classes never change, the fit recovers
the temperature that generated the labels, and the shipped value is read from the manifest."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from indolayout.inference import logits_to_classes, logits_to_probs
from indolayout.temperature import fit_temperature, nll, scaled_probs
from indolayout.weights import shipped_temperature


@pytest.mark.parametrize("name,channels", [("indolayout", 3), ("occant", 2)])
def test_unit_temperature_is_the_plain_conversion_and_classes_ignore_it(name, channels):
    logits = torch.randn(2, channels, 8, 8, generator=torch.Generator().manual_seed(0)) * 3
    assert torch.allclose(scaled_probs(name, logits, 1.0), logits_to_probs(name, logits))
    hot = scaled_probs(name, logits, 4.0)
    assert torch.allclose(hot.sum(1), torch.ones(2, 8, 8), atol=1e-6)
    if channels == 3:  # a softmax's argmax does not move with T, its peak only falls
        assert torch.equal(hot.argmax(1), logits_to_classes(name, logits))
        assert (hot.max(1).values <= logits_to_probs(name, logits).max(1).values + 1e-6).all()
    else:  # two sigmoids: each moves toward 0.5 on its own side
        p, q = torch.sigmoid(logits), torch.sigmoid(logits / 4.0)
        assert ((q - 0.5).abs() <= (p - 0.5).abs() + 1e-6).all()
        assert torch.equal(q > 0.5, p > 0.5)


def test_fit_recovers_the_generating_temperature():
    rng = np.random.default_rng(1)
    logits = torch.from_numpy(rng.normal(0, 3, (40_000, 3)).astype(np.float32))
    p = torch.softmax(logits / 2.0, 1).numpy()  # labels drawn at T = 2
    labels = torch.from_numpy((p.cumsum(1) > rng.random((len(p), 1))).argmax(1))
    fit = fit_temperature("indolayout", logits, labels)
    assert 1.8 < fit.temperature < 2.2
    assert fit.nll_after < fit.nll_before
    assert fit.nll_after == pytest.approx(nll("indolayout", logits, labels, fit.temperature))
    with pytest.raises(ValueError, match="temperature"):
        scaled_probs("indolayout", logits, 0.0)


def test_shipped_temperature_comes_from_the_manifest(tmp_path):
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "indolayout-weights-v1",
        "weights": {"a": {"temperature": {"value": 1.7}}, "b": {}}}))
    assert shipped_temperature("a", tmp_path) == 1.7
    assert shipped_temperature("b", tmp_path) == 1.0
    assert shipped_temperature("missing", tmp_path) == 1.0
    assert shipped_temperature("a.pt", tmp_path) == 1.0
