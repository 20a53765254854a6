"""ResNet-18, written here with torchvision's parameter names, so that ImageNet weights saved
by torchvision (``resnet18-*.pth``) load with :func:`load_torchvision_weights`. torchvision
itself is not a dependency (its PyPI build does not import beside the CPU torch used here).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with a residual; ``downsample`` matches shapes when needed."""

    expansion = 1

    def __init__(self, inplanes: int, planes: int, stride: int = 1, dilation: int = 1,
                 first_dilation: int | None = None) -> None:
        super().__init__()
        d1 = dilation if first_dilation is None else first_dilation
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride, d1, dilation=d1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, dilation, dilation=dilation, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = None
        if stride != 1 or inplanes != planes:
            self.downsample = nn.Sequential(nn.Conv2d(inplanes, planes, 1, stride, bias=False),
                                            nn.BatchNorm2d(planes))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet18(nn.Module):
    """ResNet-18 trunk (no classifier): ``forward`` returns the features of ``layer1`` ..
    ``layer4`` for an input (B, 3, H, W) normalised with ImageNet statistics:
    (B, 64, H/4, W/4), (B, 128, H/8, W/8), (B, 256, H/16, W/16), (B, 512, H/32, W/32);
    :meth:`encode` takes RGB in [0, 1] instead.

    ``output_stride=16`` runs ``layer4`` dilated (rate 2) instead of strided, DeepLab's
    output stride 16: layer4 is then (B, 512, H/16, W/16), with the same parameters."""

    channels: tuple[int, ...] = (64, 128, 256, 512)

    def __init__(self, output_stride: int = 32) -> None:
        super().__init__()
        if output_stride not in (16, 32):
            raise ValueError(f"output_stride must be 16 or 32, got {output_stride}")
        self.strides: tuple[int, ...] = (4, 8, 16, min(32, output_stride))
        self.conv1 = nn.Conv2d(3, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        self.layer1 = nn.Sequential(BasicBlock(64, 64), BasicBlock(64, 64))
        self.layer2 = nn.Sequential(BasicBlock(64, 128, 2), BasicBlock(128, 128))
        self.layer3 = nn.Sequential(BasicBlock(128, 256, 2), BasicBlock(256, 256))
        if output_stride == 16:
            self.layer4 = nn.Sequential(BasicBlock(256, 512, 1, dilation=2, first_dilation=1),
                                        BasicBlock(512, 512, dilation=2))
        else:
            self.layer4 = nn.Sequential(BasicBlock(256, 512, 2), BasicBlock(512, 512))
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        feats = []
        for layer in (self.layer1, self.layer2, self.layer3, self.layer4):
            x = layer(x)
            feats.append(x)
        return feats

    def encode(self, rgb: torch.Tensor) -> list[torch.Tensor]:
        """The encoder interface shared with
        :class:`~indolayout.models.efficientnet_lite.EfficientNetLite0Features`: rgb
        (B, 3, H, W) float in [0, 1] -> the four feature maps of :meth:`forward`."""
        return self(normalize_rgb(rgb))


IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def normalize_rgb(rgb: torch.Tensor) -> torch.Tensor:
    """(B, 3, H, W) float in [0, 1] -> ImageNet-normalised."""
    mean = rgb.new_tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
    std = rgb.new_tensor(IMAGENET_STD).view(1, 3, 1, 1)
    return (rgb - mean) / std


def load_torchvision_weights(model: ResNet18, path: str | Path) -> list[str]:
    """Load a torchvision ResNet-18 state dict (a local ``.pth``) into ``model``; the
    classifier (``fc.*``) is ignored. Returns the ignored keys. Raises ``FileNotFoundError``
    or ``ValueError`` naming missing / unexpected keys."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"encoder weights {str(p)!r} not found; pass a local "
                                "torchvision resnet18 .pth file (nothing is downloaded here)")
    state = torch.load(p, map_location="cpu", weights_only=True)
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    ignored = [k for k in state if k.startswith("fc.")]
    trunk = {k: v for k, v in state.items() if not k.startswith("fc.")}
    missing, unexpected = model.load_state_dict(trunk, strict=False)
    if missing or unexpected:
        raise ValueError(f"{str(p)!r} is not a torchvision ResNet-18 state dict: missing "
                         f"{missing[:5]}, unexpected {unexpected[:5]}")
    return ignored
