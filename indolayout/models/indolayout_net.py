"""IndoLayout (thesis chapter 5): an RGB encoder (ResNet-18 or EfficientNet-Lite0) -> conv
(+ max-pool) to a 128-channel token grid -> one transformer block (4-head self-attention with
a residual, learned positional embedding) -> decoder (conv, BatchNorm, ReLU, upsample) ->
3 x 128 x 128 logits over {unknown, occupied, free}; and the patch discriminator used for its
adversarial loss.

Token grid (``token_grid`` tokens per side): the encoder's features at stride
``input_size / token_grid`` become the tokens, which must be 16, 32 or 64:

* 64: the encoder's stride-32 output and a 2 x 2 max-pool. The thesis' 8 x 8 tokens at 512 px,
  and the architecture of checkpoints saved before ``token_grid`` existed (2 x 2 tokens at
  128 px: :meth:`IndoLayoutConfig.saved_defaults`).
* 32: the stride-32 output, no pool (8 x 8 at 256 px).
* 16: the encoder's last stage dilated instead of strided (output stride 16, same parameters),
  no pool: the default, 8 x 8 = 64 tokens at 128 px.

The positional embedding has ``token_grid ** 2`` entries; the decoder has log2(128 /
token_grid) up-sampling stages with ``decoder_channels`` (padded with the last value).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn

from indolayout.models.encoders import build_encoder, check_encoder

LAYOUT_SIZE = 128
FEATURE_STRIDES = (16, 32, 64)
LEGACY_DECODER_CHANNELS = (128, 128, 64, 64, 32, 32, 16)
# "standard": both residual branches and the positional embedding act from the first step
# (the shipped weights); "zero": the block starts as the identity -- per-channel branch scales
# (LayerScale) start at 0 and the positional embedding enters the attention's input only --
# so a pretrained encoder's features reach the decoder unchanged until attention has learned
ATTENTION_INITS = ("standard", "zero")


@dataclass(frozen=True)
class IndoLayoutConfig:
    """Constructor arguments (stored in checkpoints)."""

    input_size: int = 128
    token_channels: int = 128
    heads: int = 4
    attention: bool = True  # ablation switch: no attention
    decoder_channels: tuple[int, ...] = (128, 64, 32, 16)
    encoder: str = "resnet18"          # see indolayout.models.encoders
    encoder_pretrained: bool = False   # initialise the encoder with its packaged weights
    token_grid: int = 8                # tokens per side (the thesis: 8 x 8)
    attention_init: str = "standard"   # how the transformer block starts: ATTENTION_INITS

    def __post_init__(self) -> None:
        check_encoder(self.encoder, self.encoder_pretrained)
        if self.attention_init not in ATTENTION_INITS:
            raise ValueError(f"unknown attention_init {self.attention_init!r}; valid: "
                             f"{', '.join(ATTENTION_INITS)}")
        g = self.token_grid
        if g < 1 or LAYOUT_SIZE % g or g & (g - 1):
            raise ValueError(f"token_grid must be a power of two <= {LAYOUT_SIZE}, got {g}")
        stride = self.input_size / g
        if stride not in FEATURE_STRIDES:
            valid = [f"{self.input_size // s} (stride {s})" for s in FEATURE_STRIDES
                     if self.input_size % s == 0]
            raise ValueError(f"token_grid {g} at input_size {self.input_size} needs features at "
                             f"stride {stride:g}; supported strides are {FEATURE_STRIDES}, i.e. "
                             f"token grids {', '.join(valid) or 'none'} for this input size "
                             "(input_size must be a multiple of 16)")

    @property
    def grid(self) -> int:
        """Tokens per side."""
        return self.token_grid

    @property
    def feature_stride(self) -> int:
        """Input pixels per token: 16, 32 or 64."""
        return self.input_size // self.token_grid

    @staticmethod
    def saved_defaults(saved: dict[str, Any]) -> dict[str, Any]:
        """Values for fields missing from a saved config: what checkpoints written before the
        field existed were built with (ResNet-18 from scratch, ``input_size / 64`` tokens)."""
        return {"encoder": "resnet18", "encoder_pretrained": False,
                "token_grid": int(saved.get("input_size", 128)) // 64,
                "decoder_channels": LEGACY_DECODER_CHANNELS}


class TransformerBlock(nn.Module):
    """Pre-norm multi-head self-attention and MLP, each with a residual, over tokens (B, N, C).

    ``init="zero"``: each branch's output is scaled per channel by a learned vector that
    starts at 0, and the positional embedding is added to the attention's input instead of
    the residual stream, so the block is the identity at initialisation."""

    def __init__(self, channels: int, heads: int, tokens: int, init: str = "standard") -> None:
        super().__init__()
        self.pos = nn.Parameter(torch.zeros(1, tokens, channels))
        nn.init.trunc_normal_(self.pos, std=0.02)
        self.norm1 = nn.LayerNorm(channels)
        self.attn = nn.MultiheadAttention(channels, heads, batch_first=True)
        self.norm2 = nn.LayerNorm(channels)
        self.mlp = nn.Sequential(nn.Linear(channels, 2 * channels), nn.GELU(),
                                 nn.Linear(2 * channels, channels))
        self.zero_init = init == "zero"
        if self.zero_init:
            self.scale_attn = nn.Parameter(torch.zeros(channels))
            self.scale_mlp = nn.Parameter(torch.zeros(channels))

    def _attention_input(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(residual stream, normalised attention input), both (B, N, C)."""
        if self.zero_init:
            return x, self.norm1(x + self.pos)
        x = x + self.pos
        return x, self.norm1(x)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x, h = self._attention_input(x)
        a = self.attn(h, h, h, need_weights=False)[0]
        if self.zero_init:
            x = x + self.scale_attn * a
            return x + self.scale_mlp * self.mlp(self.norm2(x))
        x = x + a
        return x + self.mlp(self.norm2(x))

    def attention_weights(self, x: torch.Tensor) -> torch.Tensor:
        """Tokens (B, N, C), as :meth:`forward` takes them -> the head-averaged attention
        (B, N, N) of its self-attention (row: query, column: key; rows sum to 1)."""
        h = self._attention_input(x)[1]
        return self.attn(h, h, h, need_weights=True, average_attn_weights=True)[1]


def _up_block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True), nn.Upsample(scale_factor=2, mode="nearest"))


class IndoLayout(nn.Module):
    """``forward(rgb)``: rgb (B, 3, S, S) float in [0, 1] -> (B, 3, 128, 128) logits over
    {unknown, occupied, free} (agent at the bottom-centre, facing up)."""

    def __init__(self, config: IndoLayoutConfig | None = None, *,
                 load_pretrained: bool = True) -> None:
        """``load_pretrained``: load the encoder's packaged weights when the config asks for
        them (off when a checkpoint's state dict follows)."""
        super().__init__()
        self.config = c = config or IndoLayoutConfig()
        self.encoder = build_encoder(c.encoder, output_stride=min(c.feature_stride, 32),
                                     pretrained=c.encoder_pretrained and load_pretrained)
        pool = [nn.MaxPool2d(2)] if c.feature_stride == 64 else []
        self.reduce = nn.Sequential(nn.Conv2d(self.encoder.channels[-1], c.token_channels, 3,
                                              padding=1, bias=False),
                                    nn.BatchNorm2d(c.token_channels), nn.ReLU(inplace=True),
                                    *pool)
        self.transformer = (TransformerBlock(c.token_channels, c.heads, c.grid ** 2,
                                             c.attention_init) if c.attention else None)
        stages = int(math.log2(LAYOUT_SIZE // c.grid))
        chans = [c.token_channels, *c.decoder_channels]
        chans = (chans + [chans[-1]] * stages)[:stages + 1]
        self.decoder = nn.Sequential(*[_up_block(chans[i], chans[i + 1]) for i in range(stages)])
        self.head = nn.Conv2d(chans[stages], 3, 3, padding=1)

    def token_grid(self, rgb: torch.Tensor) -> torch.Tensor:
        """rgb (B, 3, S, S) -> the token grid (B, token_channels, grid, grid) before the
        transformer."""
        s = self.config.input_size
        if rgb.ndim != 4 or rgb.shape[1] != 3 or rgb.shape[-2:] != (s, s):
            raise ValueError(f"IndoLayout expects rgb of shape (B, 3, {s}, {s}), got "
                             f"{tuple(rgb.shape)}")
        return self.reduce(self.encoder.encode(rgb)[-1])

    def tokens(self, rgb: torch.Tensor) -> torch.Tensor:
        """rgb (B, 3, S, S) -> the transformer's input tokens (B, grid * grid, C), row-major
        over the token grid (token ``i`` covers image patch row ``i // grid``, column
        ``i % grid``)."""
        return self.token_grid(rgb).flatten(2).transpose(1, 2)

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        x = self.token_grid(rgb)
        if self.transformer is not None:
            b, ch, h, w = x.shape
            t = self.transformer(x.flatten(2).transpose(1, 2))
            x = t.transpose(1, 2).reshape(b, ch, h, w)
        return self.head(self.decoder(x))

    def to_config(self) -> dict[str, Any]:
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
