"""Temperature scaling of a mapper's logits (Guo et al., ICML 2017): one scalar ``T`` divides
every logit before the probabilities are formed, ``p = probs(logits / T)``.

``T > 1`` flattens overconfident probabilities and ``T < 1`` sharpens timid ones; the classes
(argmax, or the two-channel models' 0.5 thresholds) do not change, so a layout table's IoU
stays what it was while the probabilities an agent thresholds become honest. ``T`` is fitted
on train-side frames by minimising the negative log-likelihood of the true 3-class labels
over a log-spaced grid (the NLL of one scalar is smooth and one-dimensional: a grid is exact
enough and cannot diverge).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from indolayout.calibration import Calibration
from indolayout.inference import forward_logits, logits_to_probs, projection_from_classes
from indolayout.models import get_spec

TEMPERATURE_GRID = np.geomspace(0.25, 8.0, 61)
"""The temperatures tried (factor ~1.06 between neighbours)."""


@dataclass(frozen=True)
class TemperatureFit:
    """The fitted temperature and what it changed on the frames it was fitted on."""

    temperature: float
    nll_before: float  # mean NLL per cell (nats) at T = 1
    nll_after: float
    cells: int


def scaled_probs(name: str, logits: torch.Tensor, temperature: float = 1.0) -> torch.Tensor:
    """(B, 3, H, W) probabilities (unknown, occupied, free) of ``logits / temperature``."""
    return logits_to_probs(name, logits, temperature)


def collect_logits(name: str, model: nn.Module, dataset, max_frames: int = 256,
                   cells_per_frame: int = 2048, seed: int = 0
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """Logits and labels of ``cells_per_frame`` random cells of up to ``max_frames`` frames
    spread evenly over ``dataset`` (an :class:`~indolayout.data.dataset.IndoSceneDataset`):
    ((N, C) float32 logits, C = 3 or 2; (N,) int64 amodal classes)."""
    if len(dataset) == 0:
        raise ValueError("the dataset has no frames to fit a temperature on")
    idx = np.unique(np.linspace(0, len(dataset) - 1, min(max_frames, len(dataset))).astype(int))
    rng = np.random.default_rng(seed)
    logits, labels = [], []
    model.eval()
    with torch.no_grad():
        for i in idx:
            item = dataset[int(i)]
            proj = (projection_from_classes(item["visible"][None])
                    if get_spec(name).needs_depth else None)
            out = forward_logits(name, model, item["rgb"][None], proj)[0].float()
            flat = out.reshape(out.shape[0], -1)
            pick = torch.from_numpy(rng.choice(flat.shape[1], cells_per_frame, replace=False))
            logits.append(flat[:, pick].T)
            labels.append(item["layout"].reshape(-1)[pick])
    return torch.cat(logits), torch.cat(labels)


def nll(name: str, logits: torch.Tensor, labels: torch.Tensor, temperature: float) -> float:
    """Mean negative log-likelihood (nats per cell) of ``labels`` (N,) under the 3-class
    probabilities of ``logits`` (N, C) at ``temperature``."""
    p = scaled_probs(name, logits.T[None, :, :, None], temperature)[0, :, :, 0]  # (3, N)
    picked = p.gather(0, labels[None].long())[0].clamp_min(1e-7)
    return float(-picked.log().mean())


def fit_temperature(name: str, logits: torch.Tensor, labels: torch.Tensor,
                    grid: np.ndarray = TEMPERATURE_GRID) -> TemperatureFit:
    """The grid temperature of least NLL on (logits (N, C), labels (N,))."""
    scores = [nll(name, logits, labels, float(t)) for t in grid]
    best = float(grid[int(np.argmin(scores))])
    return TemperatureFit(best, nll(name, logits, labels, 1.0), min(scores), len(labels))


def ece_at(name: str, logits: torch.Tensor, labels: torch.Tensor, temperature: float
           ) -> dict[str, float]:
    """:class:`~indolayout.calibration.Calibration` summary of the cells at ``temperature``."""
    cal = Calibration()
    p = scaled_probs(name, logits.T[None, :, :, None], temperature)  # (1, 3, N, 1)
    cal.update(p.numpy(), labels[None, :, None].numpy())
    return cal.summary()
