"""What each model is trained on, and its loss on one batch (thesis ch. 5).

* ``indolayout``: ``L = CE_w + 0.001 * L_bdry + 0.01 * L_gen`` against the amodal layout,
  with a patch discriminator trained alternately (real = one-hot ground truth, fake = the
  softmax of the prediction). Ablation switches drop the boundary or adversarial term (and
  the attention block, a model config).
* ``ans``: two-channel BCE against the *visible* map (ANS predicts what depth would see).
* ``occant``: two-channel BCE against the amodal layout, plus the same BCE of its ANS branch
  against the visible map (OccAnt supervises both).
* ``occant_rgbd``: two-channel BCE against the amodal layout; its input projection is the
  visible map of the sample (the depth projection).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from indolayout.inference import forward_logits, projection_from_classes
from indolayout.losses import discriminator_loss, generator_loss, indolayout_loss, two_channel_bce
from indolayout.models import get_spec


def target_key(name: str) -> str:
    """The batch key a model learns to predict: ``visible`` for ANS, ``layout`` otherwise."""
    return get_spec(name).target


def model_inputs(name: str, batch: dict[str, Any], device: torch.device,
                 channels_last: bool = False) -> tuple[torch.Tensor, torch.Tensor | None]:
    """(rgb, projection or None) of a batch, on ``device``."""
    rgb = batch["rgb"].to(device)
    if channels_last:
        rgb = rgb.contiguous(memory_format=torch.channels_last)
    proj = None
    if get_spec(name).needs_depth:
        proj = projection_from_classes(batch["visible"]).to(device)
    return rgb, proj


def layout_onehot(target: torch.Tensor) -> torch.Tensor:
    """(B, H, W) classes -> (B, 3, H, W) float one-hot, the discriminator's real input."""
    return F.one_hot(target.long(), 3).permute(0, 3, 1, 2).float()


def generator_terms(name: str, model: nn.Module, batch: dict[str, Any], device: torch.device,
                    disc: nn.Module | None, use_boundary: bool, channels_last: bool
                    ) -> tuple[torch.Tensor, dict[str, float], torch.Tensor]:
    """(total loss, {term: value}, logits) of the layout network on one batch."""
    rgb, proj = model_inputs(name, batch, device, channels_last)
    target = batch[target_key(name)].to(device)
    logits = forward_logits(name, model, rgb, proj)
    spec = get_spec(name)
    if spec.adversarial:
        fake = disc(logits.softmax(1)) if disc is not None else None
        terms = indolayout_loss(logits.float(), target, None, use_boundary=use_boundary)
        if fake is not None:
            terms["gen"] = generator_loss(fake.float())
            terms["total"] = terms["total"] + 0.01 * terms["gen"]
        total = terms["total"]
    else:
        terms = {"bce": two_channel_bce(logits.float(), target)}
        if spec.aux_visible and getattr(_unwrap(model), "last_projection_logits", None) is not None:
            terms["bce_visible"] = two_channel_bce(
                _unwrap(model).last_projection_logits.float(), batch["visible"].to(device))
        total = sum(terms.values())
        terms["total"] = total
    return total, {k: float(v.detach()) for k, v in terms.items()}, logits


def discriminator_step(disc: nn.Module, optimizer: torch.optim.Optimizer,
                       logits: torch.Tensor, target: torch.Tensor) -> float:
    """One update of the patch discriminator; returns its loss."""
    optimizer.zero_grad(set_to_none=True)
    real = disc(layout_onehot(target))
    fake = disc(logits.detach().float().softmax(1))
    loss = discriminator_loss(real.float(), fake.float())
    loss.backward()
    optimizer.step()
    return float(loss.detach())


def _unwrap(model: nn.Module) -> nn.Module:
    return model.module if hasattr(model, "module") else model
