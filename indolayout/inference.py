"""One interface over every layout model: what it takes, and its output as 3-class
probabilities and classes.

Every model is evaluated through the same conversion (thesis ch. 5):

* IndoLayout: softmax over its 3 logits; classes = argmax.
* Two-channel models (ANS, OccAnt): ``p_exp = sigmoid(explored)``, ``p_occ =
  sigmoid(occupied)``; probabilities (unknown, occupied, free) = (1 - p_exp, p_exp * p_occ,
  p_exp * (1 - p_occ)); classes by the thresholds: explored = p_exp > 0.5, occupied =
  explored and p_occ > 0.5 (:func:`indolayout.models.two_channel_to_classes`).

Inputs: ``rgb`` (B, 3, S, S) float in [0, 1]; for OccAnt RGBD also ``projection``
(B, 2, 128, 128), the (occupied, explored) indicator of the depth projection, which
:func:`projection_from_classes` makes from a visible-only class map.
"""

from __future__ import annotations

from contextlib import AbstractContextManager

import torch
from torch import nn

from indolayout.models import get_spec, two_channel_to_classes
from indolayout.precision import autocast_context


def projection_from_classes(visible: torch.Tensor) -> torch.Tensor:
    """(B, 128, 128) visible-only classes {0, 1, 2} -> (B, 2, 128, 128) float (occupied,
    explored) indicators, the input of OccAnt RGBD."""
    v = visible.long()
    return torch.stack([v == 1, v > 0], 1).float()


def autocast(device: torch.device | str, enabled: bool = True) -> AbstractContextManager:
    """bfloat16 autocast (float16 on a GPU without bf16) when ``enabled``, a no-op otherwise:
    ``indolayout.precision.autocast_context(device, "bf16" | "fp32")``. To follow the
    hardware, pass ``resolve_precision("auto") == "bf16"`` as ``enabled``."""
    return autocast_context(device, "bf16" if enabled else "fp32")


def forward_logits(name: str, model: nn.Module, rgb: torch.Tensor,
                   projection: torch.Tensor | None = None) -> torch.Tensor:
    """Raw logits: (B, 3, 128, 128) for IndoLayout, (B, 2, 128, 128) otherwise."""
    if get_spec(name).needs_depth:
        if projection is None:
            raise ValueError(f"model {name!r} needs the depth projection (B, 2, 128, 128) "
                             "besides rgb; use a depth-free model or pass projection")
        return model(rgb, projection)
    return model(rgb)


def logits_to_probs(name: str, logits: torch.Tensor, temperature: float = 1.0) -> torch.Tensor:
    """Logits -> (B, 3, 128, 128) float32 probabilities over (unknown, occupied, free), of
    ``logits / temperature`` (:mod:`indolayout.temperature`; 1: the logits as they are)."""
    if not temperature > 0:
        raise ValueError(f"temperature must be > 0, got {temperature}")
    logits = logits.float() if temperature == 1.0 else logits.float() / float(temperature)
    if get_spec(name).three_class:
        return logits.softmax(1)
    p = torch.sigmoid(logits)
    p_occ, p_exp = p[:, 0], p[:, 1]
    return torch.stack([1 - p_exp, p_exp * p_occ, p_exp * (1 - p_occ)], 1)


def logits_to_classes(name: str, logits: torch.Tensor) -> torch.Tensor:
    """Logits -> (B, 128, 128) int64 classes."""
    if get_spec(name).three_class:
        return logits.argmax(1)
    return two_channel_to_classes(logits.float())


def check_rgb(rgb: torch.Tensor, input_size: int) -> None:
    """Raise a ValueError naming the problem for an input of the wrong shape or range."""
    if rgb.ndim != 4 or rgb.shape[1] != 3 or tuple(rgb.shape[-2:]) != (input_size, input_size):
        raise ValueError(f"rgb must be (B, 3, {input_size}, {input_size}) float in [0, 1], got "
                         f"shape {tuple(rgb.shape)}; resize the image to the model's input size")
    if not rgb.is_floating_point():
        raise ValueError(f"rgb must be float in [0, 1], got dtype {rgb.dtype}; divide uint8 "
                         "images by 255")
    lo, hi = float(rgb.min()), float(rgb.max())
    if lo < -1e-3 or hi > 1 + 1e-3:
        raise ValueError(f"rgb values must lie in [0, 1], got [{lo:.3g}, {hi:.3g}]; divide "
                         "uint8 images by 255")


@torch.no_grad()
def predict(name: str, model: nn.Module, rgb: torch.Tensor,
            projection: torch.Tensor | None = None, bf16: bool | None = None,
            precision: str = "auto", temperature: float = 1.0
            ) -> tuple[torch.Tensor, torch.Tensor]:
    """Eval-mode prediction: (probs (B, 3, 128, 128) float32, classes (B, 128, 128) int64).
    Checks the input's shape and range first.

    ``precision``: "auto" (bf16 autocast where the hardware has native bf16, else fp32;
    :func:`indolayout.precision.resolve_precision`), "fp32" or "bf16". ``bf16`` (the older
    switch) overrides it when given: True = "bf16", False = "fp32". ``temperature`` divides
    the logits before the probabilities (:mod:`indolayout.temperature`); classes ignore it."""
    check_rgb(rgb, model.config.input_size)
    device = next(model.parameters()).device
    if bf16 is not None:
        precision = "bf16" if bf16 else "fp32"
    with autocast_context(device, precision):
        logits = forward_logits(name, model, rgb.to(device),
                                None if projection is None else projection.to(device))
    return logits_to_probs(name, logits, temperature), logits_to_classes(name, logits)
