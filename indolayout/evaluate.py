"""Evaluate a layout model on a dataset split: the layout metrics against the amodal ground
truth (every model through the same 3-class conversion, :mod:`indolayout.inference`) and the
amodal analysis (hidden vs visible cells).

    python -m indolayout.evaluate --checkpoint weights/indolayout.pt --split main/val
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from indolayout.calibration import Calibration
from indolayout.data.dataset import IndoSceneDataset
from indolayout.inference import autocast, forward_logits, logits_to_classes, logits_to_probs
from indolayout.metrics import AmodalAccuracy, LayoutMetrics, NearWallRecall
from indolayout.objectives import model_inputs
from indolayout.onnx_backend import OrtNetwork, ort_logits


def spread_subset(n: int, max_samples: int | None) -> list[int]:
    """``max_samples`` indices spread evenly over ``range(n)`` (all when None or >= n), so a
    capped evaluation still sees every house."""
    if max_samples is None or max_samples >= n:
        return list(range(n))
    return np.linspace(0, n - 1, max_samples).round().astype(int).tolist()


@torch.no_grad()
def evaluate_model(name: str, model: nn.Module, dataset: IndoSceneDataset, *,
                   target: str = "layout", batch_size: int = 32, max_samples: int | None = None,
                   bf16: bool = True, workers: int = 0, progress: bool = False,
                   desc: str = "eval", network: OrtNetwork | None = None) -> dict[str, Any]:
    """Metrics of ``model`` (a ``MODELS`` name) on ``dataset``.

    Returns ``{"metrics": LayoutMetrics.compute() and NearWallRecall.compute() against
    batch[target], "calibration": the expected calibration error of the occupied and free
    probabilities (:class:`~indolayout.calibration.Calibration`), "frame_counts": per frame
    and class, [TP, FP, FN] (:meth:`LayoutMetrics.frame_counts`, for paired tests), "amodal":
    AmodalAccuracy.compute() (only for target "layout")}``; values in [0, 1]. ``network``: the
    model's ONNX Runtime session (:func:`indolayout.onnx_backend.load_network`) runs the
    network instead of PyTorch (fp32; ``bf16`` is then ignored)."""
    if len(dataset) == 0:
        raise ValueError("the evaluation dataset is empty")
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    data = Subset(dataset, spread_subset(len(dataset), max_samples))
    loader = DataLoader(data, batch_size=batch_size, num_workers=workers)
    metrics, amodal, near = LayoutMetrics(), AmodalAccuracy(), NearWallRecall()
    calibration = Calibration()
    for batch in tqdm(loader, desc=desc, disable=not progress, leave=False):
        rgb, proj = model_inputs(name, batch, device)
        if network is not None:  # ONNX Runtime, fp32 (bf16 does not apply)
            logits = ort_logits(name, model, network, rgb, proj)
        else:
            with autocast(device, bf16):
                logits = forward_logits(name, model, rgb, proj)
        probs = logits_to_probs(name, logits).cpu().numpy()
        pred = logits_to_classes(name, logits).cpu().numpy()
        truth = batch[target].numpy()
        metrics.update(pred, truth, probs)
        calibration.update(probs, truth)
        near.update(pred, truth)
        if target == "layout" and "visible" in batch:
            amodal.update(pred, truth, batch["visible"].numpy())
    model.train(was_training)
    out: dict[str, Any] = {"metrics": {**metrics.compute(), **near.compute()},
                           "calibration": calibration.summary(),
                           "frame_counts": metrics.frame_counts().tolist()}
    if target == "layout" and getattr(dataset, "with_visible", False):
        out["amodal"] = amodal.compute()
    return out


def main(argv: list[str] | None = None) -> int:
    from indolayout.weights import resolve_checkpoint  # lazy import: CLI only

    p = argparse.ArgumentParser(description="Evaluate a layout checkpoint on a split.")
    p.add_argument(
        "--checkpoint", required=True, help="a path, or a shipped name (indolayout, ...)"
    )
    p.add_argument("--data", default="data/indoscene")
    p.add_argument("--split", default="main/val")
    p.add_argument("--max-samples", type=int, default=None)
    p.add_argument("--batch-size", type=int, default=32)
    a = p.parse_args(argv)
    model, blob = resolve_checkpoint(a.checkpoint)
    ds = IndoSceneDataset(a.data, a.split, image_size=model.config.input_size)
    res = evaluate_model(
        blob["class"], model, ds, batch_size=a.batch_size, max_samples=a.max_samples, progress=True
    )
    res.pop("frame_counts")
    json.dump(res, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
