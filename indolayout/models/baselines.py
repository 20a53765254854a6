"""The baseline mappers, each predicting two sigmoid channels (occupied, explored) on the
128 x 128 local map:

* **ANS RGB** (Chaplot et al., ICLR 2020): ResNet-18 features -> 1x1 conv -> fully
  connected layers -> reshape -> upsampling convolutions. Trained on the *visible* map.
* **OccAnt RGB** (Ramakrishnan et al., ECCV 2020): an ANS-RGB branch predicts the visible
  projection; a UNet encodes it, fused at three scales with ResNet-18 layer1 / layer2 RGB
  features (resized to each scale), and a UNet decoder predicts the amodal map.
* **OccAnt RGBD**: the same, with the true depth projection (``visible`` map, 2 channels)
  given as input instead of the predicted one: the upper reference row (it uses depth).

Outputs are logits (B, 2, 128, 128); :func:`two_channel_to_classes` turns their sigmoid
into the 3 classes (thesis ch. 5).

``encoder`` picks the RGB encoder (``indolayout.models.encoders``: ResNet-18, the original,
or the ImageNet-pretrained EfficientNet-Lite0); the 1x1 convolutions that take its features
(ANS's squeeze, OccAnt's fusions) are sized for its channels (ResNet-18: 512 at stride 32,
64 / 128 at strides 4 / 8; EfficientNet-Lite0: 320, 24 / 40).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from indolayout.models.encoders import build_encoder, check_encoder

MAP = 128


def _encoder_saved_defaults(saved: dict[str, Any]) -> dict[str, Any]:
    """Values for fields missing from a saved config (checkpoints written before the field
    existed: ResNet-18 from scratch)."""
    return {"encoder": "resnet18", "encoder_pretrained": False}


@dataclass(frozen=True)
class ANSConfig:
    input_size: int = 128
    hidden: int = 1024
    grid: int = 8  # the FC output is reshaped to (64, grid, grid) before upsampling
    encoder: str = "resnet18"
    encoder_pretrained: bool = False

    def __post_init__(self) -> None:
        check_encoder(self.encoder, self.encoder_pretrained)

    saved_defaults = staticmethod(_encoder_saved_defaults)


class ANSRGB(nn.Module):
    """``forward(rgb)``: (B, 3, S, S) in [0, 1] -> (B, 2, 128, 128) logits (occupied,
    explored) of the visible map."""

    def __init__(self, config: ANSConfig | None = None, *, load_pretrained: bool = True) -> None:
        """``load_pretrained``: load the encoder's packaged weights when the config asks for
        them (off when a checkpoint's state dict follows)."""
        super().__init__()
        self.config = c = config or ANSConfig()
        if c.input_size % 32:
            raise ValueError(f"input_size must be a multiple of 32, got {c.input_size}")
        self.encoder = build_encoder(c.encoder, pretrained=c.encoder_pretrained and load_pretrained)
        self.squeeze = nn.Sequential(nn.Conv2d(self.encoder.channels[-1], 64, 1),
                                     nn.ReLU(inplace=True))
        feat = 64 * (c.input_size // 32) ** 2
        self.fc = nn.Sequential(nn.Linear(feat, c.hidden), nn.ReLU(inplace=True),
                                nn.Dropout(0.1), nn.Linear(c.hidden, 64 * c.grid ** 2),
                                nn.ReLU(inplace=True))
        ups, ch, size = [], 64, c.grid
        while size < MAP:
            ups += [nn.ConvTranspose2d(ch, max(16, ch // 2), 4, 2, 1),
                    nn.BatchNorm2d(max(16, ch // 2)), nn.ReLU(inplace=True)]
            ch, size = max(16, ch // 2), size * 2
        self.decoder = nn.Sequential(*ups, nn.Conv2d(ch, 2, 3, padding=1))

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        _check(rgb, self.config.input_size, "ANSRGB")
        return self.project(self.encoder.encode(rgb)[-1])

    def project(self, layer4: torch.Tensor) -> torch.Tensor:
        """The encoder's stride-32 features (B, C, S/32, S/32) (ResNet-18 layer4: C = 512)
        -> (B, 2, 128, 128) logits."""
        x = self.squeeze(layer4).flatten(1)
        x = self.fc(x).view(-1, 64, self.config.grid, self.config.grid)
        return self.decoder(x)


def _conv(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True), nn.Conv2d(cout, cout, 3, padding=1, bias=False),
                         nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


@dataclass(frozen=True)
class OccAntConfig:
    input_size: int = 128
    use_depth: bool = False  # RGBD: the true projection replaces the ANS branch
    width: int = 32
    encoder: str = "resnet18"
    encoder_pretrained: bool = False

    def __post_init__(self) -> None:
        check_encoder(self.encoder, self.encoder_pretrained)

    saved_defaults = staticmethod(_encoder_saved_defaults)


class OccAnt(nn.Module):
    """``forward(rgb, projection=None)``: rgb (B, 3, S, S) in [0, 1]; for RGBD,
    ``projection`` (B, 2, 128, 128) in [0, 1] (occupied, explored of the depth projection).
    Returns (B, 2, 128, 128) logits (occupied, explored) of the amodal map; with RGB only,
    also the ANS branch's visible-map logits via :attr:`last_projection_logits`."""

    def __init__(self, config: OccAntConfig | None = None, *,
                 load_pretrained: bool = True) -> None:
        """``load_pretrained``: load the encoder's packaged weights when the config asks for
        them (off when a checkpoint's state dict follows)."""
        super().__init__()
        self.config = c = config or OccAntConfig()
        w = c.width
        # RGB: one encoder serves the ANS branch (stride 32) and the fusion (strides 4, 8);
        # RGBD needs only the latter (EfficientNet-Lite0 then stops after its stride-8 stage)
        self.ans = None if c.use_depth else ANSRGB(
            ANSConfig(input_size=c.input_size, encoder=c.encoder,
                      encoder_pretrained=c.encoder_pretrained), load_pretrained=load_pretrained)
        self.rgb = (build_encoder(c.encoder, levels=2,
                                  pretrained=c.encoder_pretrained and load_pretrained)
                    if c.use_depth else None)
        ch = (self.rgb if c.use_depth else self.ans.encoder).channels
        self.enc1, self.enc2, self.enc3 = _conv(2, w), _conv(w, 2 * w), _conv(2 * w, 4 * w)
        self.bottom = _conv(4 * w, 8 * w)
        # fusion of RGB features at strides 4 and 8 (ResNet-18 layer1: 64 ch, layer2: 128 ch)
        # at 64, 32 and 16 cells
        self.fuse1 = nn.Conv2d(2 * w + ch[0], 2 * w, 1)
        self.fuse2 = nn.Conv2d(4 * w + ch[1], 4 * w, 1)
        self.fuse3 = nn.Conv2d(8 * w + ch[1], 8 * w, 1)
        self.dec3 = _conv(8 * w + 4 * w, 4 * w)
        self.dec2 = _conv(4 * w + 2 * w, 2 * w)
        self.dec1 = _conv(2 * w + w, w)
        self.head = nn.Conv2d(w, 2, 1)
        self.last_projection_logits: torch.Tensor | None = None

    def forward(self, rgb: torch.Tensor, projection: torch.Tensor | None = None) -> torch.Tensor:
        _check(rgb, self.config.input_size, "OccAnt")
        if self.config.use_depth:
            if projection is None or projection.shape[1:] != (2, MAP, MAP):
                raise ValueError("OccAnt RGBD needs projection (B, 2, 128, 128), the depth "
                                 "projection's (occupied, explored)")
            f1, f2 = self.rgb.encode(rgb)[:2]
            proj = projection
            self.last_projection_logits = None
        else:
            feats = self.ans.encoder.encode(rgb)
            f1, f2 = feats[:2]
            logits = self.ans.project(feats[-1])
            self.last_projection_logits = logits
            proj = torch.sigmoid(logits)
        e1 = self.enc1(proj)                                    # 128
        e2 = self.enc2(F.max_pool2d(e1, 2))                     # 64
        e2 = self.fuse1(torch.cat([e2, _resize(f1, 64)], 1))
        e3 = self.enc3(F.max_pool2d(e2, 2))                     # 32
        e3 = self.fuse2(torch.cat([e3, _resize(f2, 32)], 1))
        b = self.bottom(F.max_pool2d(e3, 2))                    # 16
        b = self.fuse3(torch.cat([b, _resize(f2, 16)], 1))
        d3 = self.dec3(torch.cat([_up(b), e3], 1))
        d2 = self.dec2(torch.cat([_up(d3), e2], 1))
        d1 = self.dec1(torch.cat([_up(d2), e1], 1))
        return self.head(d1)


def _resize(x: torch.Tensor, size: int) -> torch.Tensor:
    return F.interpolate(x, size=(size, size), mode="bilinear", align_corners=False)


def _up(x: torch.Tensor) -> torch.Tensor:
    return F.interpolate(x, scale_factor=2, mode="nearest")


def _check(rgb: torch.Tensor, size: int, name: str) -> None:
    if rgb.ndim != 4 or rgb.shape[1] != 3 or rgb.shape[-2:] != (size, size):
        raise ValueError(f"{name} expects rgb of shape (B, 3, {size}, {size}), got "
                         f"{tuple(rgb.shape)}")


def two_channel_to_classes(logits: torch.Tensor, threshold: float = 0.5) -> torch.Tensor:
    """(B, 2, H, W) logits (occupied, explored) -> (B, H, W) int64 classes: explored =
    p_exp > 0.5; occupied = explored and p_occ > 0.5; free = explored and p_occ <= 0.5;
    unknown otherwise."""
    p = torch.sigmoid(logits)
    explored = p[:, 1] > threshold
    occupied = explored & (p[:, 0] > threshold)
    out = torch.zeros_like(explored, dtype=torch.int64)
    out[explored] = 2
    out[occupied] = 1
    return out
