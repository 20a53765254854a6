"""Losses of the monocular depth network (thesis ch. 4, after P^2 Net, Yu et al. ECCV 2020).

Self-supervised: the next (or previous) frame is warped into the current one with the
predicted depth and the known relative pose (:func:`indolayout.depth.camera.warp`), and

* **photometric** error ``0.85 (1 - SSIM) / 2 + 0.15 |a - b|`` (SSIM on 3 x 3 windows, as in
  Monodepth2), averaged over **patches around keypoints**: pixels of large image gradient,
  chosen as DSO does (the strongest pixel of each block if it stands out from the block's
  median), each with its 3 x 3 neighbourhood (P^2 Net's point-patches);
* **edge-aware smoothness** of the mean-normalised disparity (Monodepth);
* **planar** consistency on low-texture superpixels (SLIC, scikit-image): the superpixel's
  3-D points are fitted with a plane ``n . X = 1`` by least squares, and the depth is pulled
  toward the plane's depth ``1 / (n . ray)`` (P^2 Net's planar term).

Supervised (the upper bound): L1 on log depth over the pixels with a depth reading.

The keypoint and superpixel masks are computed on the CPU with numpy / scikit-image, per frame,
in the data loader (:func:`keypoint_patch_mask`, :func:`planar_superpixels`).
"""

from __future__ import annotations

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from skimage.color import rgb2gray
from skimage.filters import sobel
from skimage.segmentation import slic

SSIM_C1, SSIM_C2 = 0.01 ** 2, 0.03 ** 2
SSIM_WEIGHT = 0.85


def ssim_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(B, C, H, W) images in [0, 1] -> (B, C, H, W) ``(1 - SSIM) / 2`` in [0, 1] on 3 x 3
    windows (reflection padded)."""
    a, b = F.pad(a, (1, 1, 1, 1), mode="reflect"), F.pad(b, (1, 1, 1, 1), mode="reflect")
    mu_a, mu_b = F.avg_pool2d(a, 3, 1), F.avg_pool2d(b, 3, 1)
    var_a = F.avg_pool2d(a * a, 3, 1) - mu_a ** 2
    var_b = F.avg_pool2d(b * b, 3, 1) - mu_b ** 2
    cov = F.avg_pool2d(a * b, 3, 1) - mu_a * mu_b
    num = (2 * mu_a * mu_b + SSIM_C1) * (2 * cov + SSIM_C2)
    den = (mu_a ** 2 + mu_b ** 2 + SSIM_C1) * (var_a + var_b + SSIM_C2)
    return ((1 - num / den) / 2).clamp(0, 1)


def photometric_error(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(B, 3, H, W) images in [0, 1] -> (B, 1, H, W) per-pixel error
    ``0.85 (1 - SSIM) / 2 + 0.15 |a - b|``, averaged over channels."""
    l1 = (a - b).abs().mean(1, keepdim=True)
    return SSIM_WEIGHT * ssim_distance(a, b).mean(1, keepdim=True) + (1 - SSIM_WEIGHT) * l1


def masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of ``values`` where ``mask`` (broadcastable, bool or 0/1) is set; 0 if empty."""
    m = mask.to(values.dtype).expand_as(values)
    return (values * m).sum() / m.sum().clamp_min(1.0)


def keypoint_patch_mask(rgb: np.ndarray, block: int = 8, min_gradient: float = 0.04,
                        patch: int = 3) -> np.ndarray:
    """(H, W, 3) uint8 -> (H, W) bool: the 3 x 3 patches around DSO-style keypoints.

    The gradient magnitude is the Sobel filter of the grey image (values in [0, 1]). In each
    ``block`` x ``block`` block the strongest pixel is a keypoint when its gradient exceeds
    the block's median by ``min_gradient``; each keypoint's ``patch`` x ``patch``
    neighbourhood is set."""
    g = sobel(rgb2gray(rgb)).astype(np.float32)
    h, w = g.shape
    hb, wb = h // block, w // block
    blocks = g[:hb * block, :wb * block].reshape(hb, block, wb, block).transpose(0, 2, 1, 3)
    flat = blocks.reshape(hb, wb, -1)
    best = flat.argmax(-1)
    strong = flat.max(-1) > np.median(flat, -1) + min_gradient
    keys = np.zeros((h, w), bool)
    bi, bj = np.nonzero(strong)
    r = bi * block + best[bi, bj] // block
    c = bj * block + best[bi, bj] % block
    keys[r, c] = True
    k = np.ones((patch, patch), np.uint8)
    return cv2.dilate(keys.view(np.uint8), k).astype(bool)


def planar_superpixels(rgb: np.ndarray, n_segments: int = 48, max_gradient: float = 0.02,
                       min_pixels: int = 40) -> np.ndarray:
    """(H, W, 3) uint8 -> (H, W) int64 labels: low-texture SLIC superpixels numbered 0.., and
    -1 elsewhere. A superpixel counts as low-texture (planar, after P^2 Net) when its mean
    Sobel gradient is below ``max_gradient`` and it has at least ``min_pixels`` pixels."""
    seg = slic(rgb, n_segments=n_segments, compactness=10.0, start_label=0)
    g = sobel(rgb2gray(rgb))
    out = np.full(seg.shape, -1, np.int64)
    k = 0
    for s in range(int(seg.max()) + 1):
        m = seg == s
        n = int(m.sum())
        if n >= min_pixels and float(g[m].mean()) < max_gradient:
            out[m] = k
            k += 1
    return out


def plane_depth(points: torch.Tensor, rays: torch.Tensor, labels: torch.Tensor,
                ridge: float = 1e-4) -> tuple[torch.Tensor, torch.Tensor]:
    """The depth of the least-squares plane of every superpixel, at each of its pixels.

    Args:
        points: (B, 3, H, W) camera points (X, Y, Z) of the predicted depth.
        rays: (B, 3, H, W) the pixels' rays (X / Z, Y / Z, 1).
        labels: (B, H, W) int64 superpixel ids, -1 outside any (ids are per image).
        ridge: Tikhonov term of the 3 x 3 normal equations.

    Returns:
        (depth of the plane (B, 1, H, W), mask (B, 1, H, W) bool of the labelled pixels). The
        plane ``n . X = 1`` minimises ``sum (n . X_i - 1)^2`` over the superpixel; its depth
        along pixel ray r is ``1 / (n . r)``.
    """
    b, _, h, w = points.shape
    lab = labels.reshape(b, -1)
    mask = lab >= 0
    if not bool(mask.any()):
        return torch.zeros(b, 1, h, w, dtype=points.dtype, device=points.device), \
            mask.reshape(b, 1, h, w)
    k = int(lab.max()) + 1
    idx = torch.where(mask, lab, torch.full_like(lab, k))   # k: the "no superpixel" bin
    x = points.reshape(b, 3, -1).transpose(1, 2)             # (B, N, 3)
    outer = (x[..., :, None] * x[..., None, :]).reshape(b, -1, 9)
    ata = torch.zeros(b, k + 1, 9, dtype=x.dtype, device=x.device)
    ata.scatter_add_(1, idx[..., None].expand(-1, -1, 9), outer)
    atb = torch.zeros(b, k + 1, 3, dtype=x.dtype, device=x.device)
    atb.scatter_add_(1, idx[..., None].expand(-1, -1, 3), x)
    eye = torch.eye(3, dtype=x.dtype, device=x.device)
    normal = torch.linalg.solve(ata.reshape(b, k + 1, 3, 3) + ridge * eye, atb[..., None])[..., 0]
    n_pix = torch.gather(normal, 1, idx[..., None].expand(-1, -1, 3))   # (B, N, 3)
    r = rays.reshape(b, 3, -1).transpose(1, 2)
    denom = (n_pix * r).sum(-1)
    ok = mask & (denom > 1e-6)
    depth = torch.where(ok, 1.0 / denom.clamp_min(1e-6), torch.zeros_like(denom))
    return depth.reshape(b, 1, h, w), ok.reshape(b, 1, h, w)


def edge_aware_smoothness(disparity: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Mean ``|d_x d*| exp(-|d_x I|) + |d_y d*| exp(-|d_y I|)`` of the mean-normalised
    disparity ``d* = d / mean(d)`` (B, 1, H, W), with image gradients of ``image`` (B, 3, H, W)."""
    d = disparity / disparity.mean((2, 3), keepdim=True).clamp_min(1e-7)
    dx = (d[..., :, 1:] - d[..., :, :-1]).abs()
    dy = (d[..., 1:, :] - d[..., :-1, :]).abs()
    ix = (image[..., :, 1:] - image[..., :, :-1]).abs().mean(1, keepdim=True)
    iy = (image[..., 1:, :] - image[..., :-1, :]).abs().mean(1, keepdim=True)
    return (dx * torch.exp(-ix)).mean() + (dy * torch.exp(-iy)).mean()


def log_l1(pred: torch.Tensor, truth: torch.Tensor, max_depth: float) -> torch.Tensor:
    """Supervised loss: mean ``|log pred - log truth|`` over pixels with a reading
    (0 < truth <= ``max_depth``)."""
    valid = (truth > 0) & (truth <= max_depth)
    diff = (pred.clamp_min(1e-3).log() - truth.clamp_min(1e-3).log()).abs()
    return masked_mean(diff, valid)
