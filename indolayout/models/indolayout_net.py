"""IndoLayout (thesis chapter 5): ResNet-18 -> conv + max-pool to a 128-channel token grid ->
one transformer block (4-head self-attention with a residual, learned positional embedding)
-> decoder (conv, BatchNorm, ReLU, upsample) -> 3 x 128 x 128 logits over {unknown,
occupied, free}; and the patch discriminator used for its adversarial loss.

Token grid: ResNet-18's layer4 has stride 32 and the max-pool halves it, so an input of
S x S pixels gives (S / 64) x (S / 64) tokens: 8 x 8 = 64 tokens at 512 (the thesis), 4 x 4
at 256, 2 x 2 at 128. The positional embedding is sized for the configured input.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn

from indolayout.models.resnet import ResNet18, normalize_rgb

LAYOUT_SIZE = 128


@dataclass(frozen=True)
class IndoLayoutConfig:
    """Constructor arguments (stored in checkpoints)."""

    input_size: int = 128
    token_channels: int = 128
    heads: int = 4
    attention: bool = True  # ablation switch: no attention
    decoder_channels: tuple[int, ...] = (128, 128, 64, 64, 32, 32, 16)

    def __post_init__(self) -> None:
        if self.input_size % 64 or self.input_size < 64:
            raise ValueError(f"input_size must be a multiple of 64 (>= 64), got {self.input_size}")

    @property
    def grid(self) -> int:
        return self.input_size // 64


class TransformerBlock(nn.Module):
    """Pre-norm multi-head self-attention and MLP, each with a residual, over tokens (B, N, C)."""

    def __init__(self, channels: int, heads: int, tokens: int) -> None:
        super().__init__()
        self.pos = nn.Parameter(torch.zeros(1, tokens, channels))
        nn.init.trunc_normal_(self.pos, std=0.02)
        self.norm1 = nn.LayerNorm(channels)
        self.attn = nn.MultiheadAttention(channels, heads, batch_first=True)
        self.norm2 = nn.LayerNorm(channels)
        self.mlp = nn.Sequential(nn.Linear(channels, 2 * channels), nn.GELU(),
                                 nn.Linear(2 * channels, channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.pos
        h = self.norm1(x)
        x = x + self.attn(h, h, h, need_weights=False)[0]
        return x + self.mlp(self.norm2(x))


def _up_block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True), nn.Upsample(scale_factor=2, mode="nearest"))


class IndoLayout(nn.Module):
    """``forward(rgb)``: rgb (B, 3, S, S) float in [0, 1] -> (B, 3, 128, 128) logits over
    {unknown, occupied, free} (agent at the bottom-centre, facing up)."""

    def __init__(self, config: IndoLayoutConfig | None = None) -> None:
        super().__init__()
        self.config = c = config or IndoLayoutConfig()
        self.encoder = ResNet18()
        self.reduce = nn.Sequential(nn.Conv2d(512, c.token_channels, 3, padding=1, bias=False),
                                    nn.BatchNorm2d(c.token_channels), nn.ReLU(inplace=True),
                                    nn.MaxPool2d(2))
        self.transformer = (TransformerBlock(c.token_channels, c.heads, c.grid ** 2)
                            if c.attention else None)
        stages = int(math.log2(LAYOUT_SIZE // c.grid))
        chans = [c.token_channels, *c.decoder_channels]
        chans = (chans + [chans[-1]] * stages)[:stages + 1]
        self.decoder = nn.Sequential(*[_up_block(chans[i], chans[i + 1]) for i in range(stages)])
        self.head = nn.Conv2d(chans[stages], 3, 3, padding=1)

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        s = self.config.input_size
        if rgb.ndim != 4 or rgb.shape[1] != 3 or rgb.shape[-2:] != (s, s):
            raise ValueError(f"IndoLayout expects rgb of shape (B, 3, {s}, {s}), got "
                             f"{tuple(rgb.shape)}")
        x = self.reduce(self.encoder(normalize_rgb(rgb))[-1])
        if self.transformer is not None:
            b, ch, h, w = x.shape
            t = self.transformer(x.flatten(2).transpose(1, 2))
            x = t.transpose(1, 2).reshape(b, ch, h, w)
        return self.head(self.decoder(x))

    def to_config(self) -> dict:
        return asdict(self.config)


class PatchDiscriminator(nn.Module):
    """PatchGAN critic on a layout (B, 3, 128, 128) of class probabilities (real: one-hot
    ground truth; fake: softmax of a prediction) -> (B, 1, 8, 8) patch logits."""

    def __init__(self, channels: int = 32) -> None:
        super().__init__()
        layers, cin = [], 3
        for k, cout in enumerate((channels, 2 * channels, 4 * channels, 8 * channels)):
            layers += [nn.Conv2d(cin, cout, 4, 2, 1, bias=k == 0)]
            if k:
                layers += [nn.BatchNorm2d(cout)]
            layers += [nn.LeakyReLU(0.2, inplace=True)]
            cin = cout
        layers += [nn.Conv2d(cin, 1, 3, 1, 1)]
        self.net = nn.Sequential(*layers)

    def forward(self, layout: torch.Tensor) -> torch.Tensor:
        return self.net(layout)
