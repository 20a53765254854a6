"""What the layout models look at (thesis Fig. 6.1): GradCAM saliency on the occupied and free
outputs, IndoLayout's self-attention weights, and the numbers that test the claim that the
models attend to the surfaces that carry the labels.

GradCAM (Selvaraju et al., 2017) at one encoder level ``L`` (feature maps ``A`` (B, K, h, w)):
the score of output class ``c`` is ``S_c = sum of p_c over the cells predicted c`` (``p`` the
3-class probabilities of :func:`indolayout.inference.logits_to_probs`, classes from
:func:`~indolayout.inference.logits_to_classes`); weights ``alpha_k = mean_hw dS_c/dA_k``; the
map is ``relu(sum_k alpha_k A_k)``, bilinearly up-sampled to the image. Every supported model
(IndoLayout, ANS RGB, OccAnt RGB) reads the RGB through one encoder whose every path to the
output passes level 1 (stride 8) or later; level 1 is the deepest level that *all* of a
model's RGB paths pass for OccAnt too (its decoder also takes the stride-4 and stride-8
features), hence the default.

Pixel surfaces, from the frame's depth (:func:`pointnav_env.local_maps.pixel_cells`, the
camera of the dataset) and its amodal label (agent at the bottom-centre, 0.025 m cells):

* ``occupied surface``: the pixel hits something inside the 3.2 m map at most 1.5 m above
  the floor (the top of the obstacle band), and the label is occupied within one cell of
  where it lands: obstacles and their foot, where they meet the floor;
* ``floor``: the pixel hits the floor (< 0.1 m high) inside the map where the label is free,
  and is not on the occupied surface (an obstacle's foot).

The focus ratio of a saliency map on a surface is ``(share of saliency on the surface) /
(share of pixels on the surface)``: 1 is no preference, above 1 the map concentrates there.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from scipy import ndimage
from torch import nn

from indolayout.inference import logits_to_classes, logits_to_probs
from pointnav_env.conventions import FREE, OBSTACLE_MAX_HEIGHT, OCCUPIED
from pointnav_env.local_maps import pixel_cells

SUPPORTED = ("indolayout", "ans", "occant")
TARGETS: dict[str, int] = {"occupied": OCCUPIED, "free": FREE}
FLOOR_MAX_HEIGHT = 0.1  # m: a pixel this low is on the floor
DEFAULT_LEVEL = 1       # encoder level (0..3: strides 4, 8, 16, 32)


def rgb_encoder(name: str, model: nn.Module) -> nn.Module:
    """The encoder that reads the RGB of model ``name`` (one of :data:`SUPPORTED`)."""
    if name not in SUPPORTED:
        raise ValueError(f"saliency supports the RGB-only models {', '.join(SUPPORTED)}; got "
                         f"{name!r} (OccAnt RGBD and the depth networks also read depth)")
    return model.ans.encoder if name == "occant" else model.encoder


@contextmanager
def captured_level(encoder: nn.Module, level: int) -> Iterator[list[torch.Tensor]]:
    """While active, every ``encoder.encode`` call appends its level-``level`` feature map
    (B, C, h, w) to the yielded list; the model's forward is otherwise unchanged."""
    original = encoder.encode
    store: list[torch.Tensor] = []

    def encode(rgb: torch.Tensor) -> list[torch.Tensor]:
        feats = original(rgb)
        if not 0 <= level < len(feats):
            raise ValueError(f"encoder level {level} out of range: it has {len(feats)} levels")
        store.append(feats[level])
        return feats

    encoder.encode = encode
    try:
        yield store
    finally:
        del encoder.encode  # the instance attribute; the class method shows again


def class_score(name: str, logits: torch.Tensor, target: int) -> torch.Tensor:
    """(B,) ``sum of p_target over the cells predicted target``, per frame."""
    probs = logits_to_probs(name, logits)[:, target]
    chosen = (logits_to_classes(name, logits.detach()) == target).to(probs.dtype)
    return (probs * chosen).flatten(1).sum(1)


def gradcam(name: str, model: nn.Module, rgb: torch.Tensor, targets: tuple[int, ...],
            level: int = DEFAULT_LEVEL) -> dict[int, np.ndarray]:
    """GradCAM of each target class: ``{target: (B, H, W) float32 >= 0}`` at the image's
    resolution (the module docstring); all zero where the score has no positive evidence."""
    encoder = rgb_encoder(name, model)
    with torch.enable_grad(), captured_level(encoder, level) as store:
        logits = model(rgb)
        feats = store[0]
        out = {}
        for i, t in enumerate(targets):
            score = class_score(name, logits, t).sum()
            (grad,) = torch.autograd.grad(score, feats, retain_graph=i + 1 < len(targets),
                                          allow_unused=True)
            grad = torch.zeros_like(feats) if grad is None else grad
            cam = F.relu((grad.mean((2, 3), keepdim=True) * feats).sum(1, keepdim=True))
            cam = F.interpolate(cam, size=rgb.shape[-2:], mode="bilinear", align_corners=False)
            out[t] = cam[:, 0].detach().float().numpy()
    return out


def attention_maps(model: nn.Module, rgb: torch.Tensor) -> torch.Tensor:
    """IndoLayout's head-averaged self-attention (B, N, N): row = query token, column = key
    token, tokens in row-major order over the ``grid x grid`` token grid; rows sum to 1."""
    if getattr(model, "transformer", None) is None:
        raise ValueError("this model has no self-attention block (an ablation without "
                         "attention, or not IndoLayout)")
    with torch.no_grad():
        return model.transformer.attention_weights(model.tokens(rgb))


@dataclass(frozen=True)
class Surfaces:
    """Boolean pixel masks (B, H, W) of one batch: see the module docstring."""

    occupied: np.ndarray
    floor: np.ndarray

    def of(self, target: int) -> np.ndarray:
        """The surface that carries ``target``'s labels: occupied -> occupied, free -> floor."""
        return self.occupied if target == OCCUPIED else self.floor


def surfaces(depth: np.ndarray, layout: np.ndarray) -> Surfaces:
    """Pixel surfaces of a batch: depth (B, H, W) m (0: no hit), layout (B, 128, 128) amodal
    classes -> :class:`Surfaces`."""
    occ_masks, floor_masks = [], []
    for d, lab in zip(depth, layout, strict=True):
        n = lab.shape[0]
        row, col, height, hit = pixel_cells(d, size=n)
        inside = hit & (row >= 0) & (row < n) & (col >= 0) & (col < n)
        r, c = np.clip(row, 0, n - 1), np.clip(col, 0, n - 1)
        occ_near = ndimage.binary_dilation(lab == OCCUPIED, structure=np.ones((3, 3), bool))
        occupied = inside & (height <= OBSTACLE_MAX_HEIGHT) & occ_near[r, c]
        occ_masks.append(occupied)
        floor_masks.append(inside & ~occupied & (height < FLOOR_MAX_HEIGHT) & (lab[r, c] == FREE))
    return Surfaces(np.stack(occ_masks), np.stack(floor_masks))


def focus_ratio(cam: np.ndarray, surface: np.ndarray) -> np.ndarray:
    """(B,) share of each frame's saliency on the surface over the surface's share of pixels;
    NaN where the frame has no saliency or no surface pixel."""
    total = cam.reshape(len(cam), -1).sum(1)
    on = (cam * surface).reshape(len(cam), -1).sum(1)
    share = surface.reshape(len(surface), -1).mean(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = (on / total) / share
    return np.where((total > 0) & (share > 0), ratio, np.nan)


def token_shares(mask: np.ndarray, grid: int) -> np.ndarray:
    """(B, H, W) pixel mask -> (B, grid * grid) share of each token's patch in the mask
    (row-major tokens, as :func:`attention_maps`)."""
    b, h, w = mask.shape
    patches = mask.reshape(b, grid, h // grid, grid, w // grid)
    return patches.mean((2, 4)).reshape(b, grid * grid)


def attention_focus(attn: np.ndarray, surface_tokens: np.ndarray) -> np.ndarray:
    """(B,) attention of the surface's tokens on the surface's tokens, over the surface's
    share of tokens (1: no preference). ``attn`` (B, N, N), ``surface_tokens`` (B, N) bool;
    NaN for a frame with no surface token or only surface tokens."""
    out = np.full(len(attn), np.nan)
    for i, (a, s) in enumerate(zip(attn, surface_tokens, strict=True)):
        if 0 < s.sum() < len(s):
            out[i] = a[s][:, s].sum(1).mean() / s.mean()
    return out
