"""Training losses (thesis ch. 5).

IndoLayout: ``L = L_CE + 0.001 * L_bdry + 0.01 * L_gen`` with class-weighted cross-entropy
(weights 1, 3, 2 for unknown, occupied, free, as in the public code), a boundary loss (L1
between the norm of the spatial gradient of the predicted class probabilities and the true
boundary map) and the generator's adversarial loss against a patch discriminator.
Baselines: binary cross-entropy on the (occupied, explored) channels.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

CLASS_WEIGHTS = (1.0, 3.0, 2.0)


@dataclass(frozen=True)
class LossWeights:
    boundary: float = 0.001
    adversarial: float = 0.01
    class_weights: tuple[float, float, float] = CLASS_WEIGHTS


def spatial_gradient_norm(x: torch.Tensor) -> torch.Tensor:
    """(B, C, H, W) -> (B, 1, H, W): the norm over channels of forward differences in x
    and y (zero-padded at the far edges)."""
    dx = F.pad(x[..., :, 1:] - x[..., :, :-1], (0, 1, 0, 0))
    dy = F.pad(x[..., 1:, :] - x[..., :-1, :], (0, 0, 0, 1))
    return torch.sqrt((dx ** 2 + dy ** 2).sum(1, keepdim=True) + 1e-12)


def boundary_map(target: torch.Tensor) -> torch.Tensor:
    """(B, H, W) class indices -> (B, 1, H, W) float: the gradient norm of the one-hot map,
    i.e. nonzero exactly where the class changes."""
    onehot = F.one_hot(target.long(), 3).permute(0, 3, 1, 2).float()
    return spatial_gradient_norm(onehot)


def boundary_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L1 between the gradient norm of the softmax prediction and the true boundary map."""
    return F.l1_loss(spatial_gradient_norm(logits.softmax(1)), boundary_map(target))


def weighted_ce(logits: torch.Tensor, target: torch.Tensor,
                weights: tuple[float, float, float] = CLASS_WEIGHTS) -> torch.Tensor:
    return F.cross_entropy(logits, target.long(), weight=logits.new_tensor(weights))


def generator_loss(disc_fake_logits: torch.Tensor) -> torch.Tensor:
    """Non-saturating GAN loss for the layout network: make the critic call fakes real."""
    return F.binary_cross_entropy_with_logits(disc_fake_logits, torch.ones_like(disc_fake_logits))


def discriminator_loss(real_logits: torch.Tensor, fake_logits: torch.Tensor) -> torch.Tensor:
    return 0.5 * (F.binary_cross_entropy_with_logits(real_logits, torch.ones_like(real_logits))
                  + F.binary_cross_entropy_with_logits(fake_logits, torch.zeros_like(fake_logits)))


def indolayout_loss(logits: torch.Tensor, target: torch.Tensor,
                    disc_fake_logits: torch.Tensor | None = None,
                    w: LossWeights = LossWeights(), use_boundary: bool = True
                    ) -> dict[str, torch.Tensor]:
    """Terms and total: ``{"ce", "boundary", "gen", "total"}`` (absent terms are 0)."""
    ce = weighted_ce(logits, target, w.class_weights)
    bd = boundary_loss(logits, target) if use_boundary else logits.new_zeros(())
    gen = generator_loss(disc_fake_logits) if disc_fake_logits is not None else logits.new_zeros(())
    return {"ce": ce, "boundary": bd, "gen": gen,
            "total": ce + w.boundary * bd + w.adversarial * gen}


def two_channel_targets(target: torch.Tensor) -> torch.Tensor:
    """(B, H, W) classes -> (B, 2, H, W) float (occupied, explored) targets."""
    t = target.long()
    return torch.stack([t == 1, t > 0], 1).float()


def two_channel_bce(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """BCE of (occupied, explored) logits (B, 2, H, W) against class targets (B, H, W).
    Occupancy is only supervised where the cell is explored (known)."""
    t = two_channel_targets(target)
    explored = F.binary_cross_entropy_with_logits(logits[:, 1], t[:, 1])
    occ = F.binary_cross_entropy_with_logits(logits[:, 0], t[:, 0], reduction="none")
    known = t[:, 1]
    return explored + (occ * known).sum() / known.sum().clamp_min(1.0)
