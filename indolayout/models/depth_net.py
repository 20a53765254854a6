"""The monocular depth network and the ``depth_rgb`` layout model built on it.

:class:`DepthRGB` predicts a z-depth image from one RGB frame (the shared encoder of
``indolayout.models.encoders`` + a U-Net decoder with skip connections at strides 16, 8 and 4,
sigmoid disparity as in Monodepth2), and ``forward(rgb)`` turns that depth into the
visible-only local map with the depth projection every depth mapper uses
(``pointnav_env.local_maps.visible_local_map``), as 3-class logits: the thesis' rejected route
(RGB -> depth -> projected map) behind the same interface as the layout models, so the layout
tables, the mappers and PointNav take it like any other model. The projection is not
differentiable; the network is trained on depth losses (:mod:`indolayout.depth`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from indolayout.models.baselines import _check
from indolayout.models.encoders import build_encoder, check_encoder
from pointnav_env.conventions import CAMERA_HEIGHT, HFOV_DEG
from pointnav_env.local_maps import visible_local_map

MAP = 128
ONE_HOT_LOGIT = 8.0  # logit of the projected class (softmax ~ 0.9993 on it)


@dataclass(frozen=True)
class DepthRGBConfig:
    input_size: int = 128
    encoder: str = "resnet18"
    encoder_pretrained: bool = False
    min_depth: float = 0.1      # m: the disparity's range
    max_depth: float = 20.0     # m
    hfov_deg: float = HFOV_DEG  # the camera the projection assumes
    camera_height: float = CAMERA_HEIGHT  # m
    project_max_depth: float = 6.0  # m: predicted depth beyond this is not projected

    def __post_init__(self) -> None:
        check_encoder(self.encoder, self.encoder_pretrained)
        if not 0 < self.min_depth < self.max_depth:
            raise ValueError(f"need 0 < min_depth < max_depth, got {self.min_depth}, "
                             f"{self.max_depth}")

    @staticmethod
    def saved_defaults(saved: dict[str, Any]) -> dict[str, Any]:
        return {}


def _block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout),
                         nn.ELU(inplace=True))


class DepthRGB(nn.Module):
    """``predict_depth(rgb)``: (B, 3, S, S) in [0, 1] -> (B, 1, S, S) z-depth (m);
    ``forward(rgb)``: -> (B, 3, 128, 128) logits of (unknown, occupied, free), the projection
    of that depth (visible-only: no amodal completion)."""

    def __init__(self, config: DepthRGBConfig | None = None, *, load_pretrained: bool = True
                 ) -> None:
        super().__init__()
        self.config = c = config or DepthRGBConfig()
        if c.input_size % 32:
            raise ValueError(f"input_size must be a multiple of 32, got {c.input_size}")
        self.encoder = build_encoder(c.encoder, pretrained=c.encoder_pretrained and load_pretrained)
        ch = self.encoder.channels                      # strides 4, 8, 16, 32
        widths = (128, 96, 64)                          # decoder at strides 16, 8, 4
        self.up, cin = nn.ModuleList(), ch[3]
        for skip, w in zip((ch[2], ch[1], ch[0]), widths, strict=False):
            self.up.append(nn.ModuleDict({"reduce": _block(cin, w), "fuse": _block(w + skip, w)}))
            cin = w
        self.head = nn.Sequential(_block(cin, 32), nn.Upsample(scale_factor=2, mode="bilinear",
                                                                align_corners=False),
                                  _block(32, 16), nn.Conv2d(16, 1, 3, padding=1))

    def disparity(self, rgb: torch.Tensor) -> torch.Tensor:
        """(B, 3, S, S) in [0, 1] -> (B, 1, S, S) sigmoid disparity in (0, 1)."""
        _check(rgb, self.config.input_size, "DepthRGB")
        feats = self.encoder.encode(rgb)
        x = feats[3]
        for stage, skip in zip(self.up, (feats[2], feats[1], feats[0]), strict=False):
            x = stage["reduce"](x)
            x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = stage["fuse"](torch.cat([x, skip], 1))
        x = self.head(x)                                 # stride 2
        x = F.interpolate(x, size=rgb.shape[-2:], mode="bilinear", align_corners=False)
        return torch.sigmoid(x)

    def disparity_to_depth(self, disparity: torch.Tensor) -> torch.Tensor:
        """Sigmoid disparity (0, 1) -> depth in [min_depth, max_depth] m."""
        lo, hi = 1.0 / self.config.max_depth, 1.0 / self.config.min_depth
        return 1.0 / (lo + (hi - lo) * disparity)

    def predict_depth(self, rgb: torch.Tensor) -> torch.Tensor:
        """(B, 3, S, S) in [0, 1] -> (B, 1, S, S) float32 z-depth (m)."""
        return self.disparity_to_depth(self.disparity(rgb).float())

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        return self.logits_from_depth(self.predict_depth(rgb)).to(rgb.device)

    def logits_from_depth(self, depth: torch.Tensor) -> torch.Tensor:
        """(B, 1, S, S) z-depth (m) -> (B, 3, 128, 128) one-hot logits of its projection
        (on the CPU): the part of :meth:`forward` after the network."""
        c = self.config
        depth = depth.detach().cpu().numpy()[:, 0]
        classes = np.stack([visible_local_map(d, hfov_deg=c.hfov_deg,
                                              camera_height=c.camera_height,
                                              max_depth=c.project_max_depth) for d in depth])
        one_hot = F.one_hot(torch.from_numpy(classes.astype(np.int64)), 3).permute(0, 3, 1, 2)
        return one_hot.float() * ONE_HOT_LOGIT
