"""What defines a layout training run: :class:`TrainConfig`, its presets (``cpu`` | ``paper``
| ``tiny``), which of its keys a resumed run must share, and the model it builds."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import torch

from indolayout.models import ENCODERS, MODELS, get_spec
from indolayout.precision import PRECISIONS


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a training run (saved in every checkpoint)."""

    model: str = "indolayout"
    data_root: str = "data/indoscene"
    train_split: str = "main/train"
    val_split: str = "main/val"
    input_size: int = 128
    batch_size: int = 16
    epochs: int = 1
    max_steps: int | None = None
    lr: float = 5e-4
    weight_decay: float = 1e-4
    warmup_steps: int = 100
    disc_lr: float = 1e-4
    attention: bool = True       # IndoLayout ablation switches
    discriminator: bool = True
    boundary: bool = True
    augment: bool = True
    augment_look: str = "standard"  # a key of indolayout.data.dataset.AUGMENTS
    seed: int = 0
    workers: int = 1
    val_every: int = 250
    val_samples: int | None = 600
    patience: int = 4
    precision: str = "auto"      # auto | fp32 | bf16 (auto: bf16 only with native hardware bf16)
    channels_last: bool = True
    encoder: str = "resnet18"    # resnet18 | efficientnet_lite0 (indolayout.models.encoders)
    encoder_pretrained: bool | None = None  # None: the packaged weights where there are some
    encoder_weights: str | None = None       # a local torchvision ResNet-18 file
    token_grid: int | None = None            # IndoLayout tokens per side (None: the model's 8)
    attention_init: str = "standard"         # IndoLayout's transformer start: standard | zero
    init_from: str | None = None  # fine-tune: start from this checkpoint's weights (same model)
    checkpoint_minutes: float = 5.0
    log_every: int = 20

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"unknown model {self.model!r}; valid models: {', '.join(MODELS)}")
        if MODELS[self.model].trainer != "experiments.train_mapper":
            raise ValueError(f"{self.model!r} is not trained on layouts; train it with "
                             f"`python -m {MODELS[self.model].trainer}`")
        if not MODELS[self.model].tokens and not (self.attention and self.discriminator
                                               and self.boundary):
            raise ValueError("the ablation switches (no attention / discriminator / boundary) "
                             "apply to indolayout only")
        from indolayout.data.dataset import AUGMENTS

        if self.augment_look not in AUGMENTS:
            raise ValueError(f"unknown augment_look {self.augment_look!r}; valid: "
                             f"{', '.join(AUGMENTS)}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"unknown precision {self.precision!r}; valid: "
                             f"{', '.join(PRECISIONS)}")
        if self.encoder not in ENCODERS:
            raise ValueError(f"unknown encoder {self.encoder!r}; valid encoders: "
                             f"{', '.join(ENCODERS)}")
        if self.encoder_weights and self.encoder != "resnet18":
            raise ValueError("--encoder-weights is a torchvision ResNet-18 file; it needs "
                             "--encoder resnet18 (efficientnet_lite0 loads its packaged weights)")
        if self.token_grid is not None and not MODELS[self.model].tokens:
            raise ValueError("--token-grid applies to indolayout only")
        if self.attention_init != "standard" and not MODELS[self.model].tokens:
            raise ValueError("--attention-init applies to indolayout only")

    @property
    def pretrained_encoder(self) -> bool:
        """Whether the model's encoder starts from its packaged weights (``encoder_pretrained``
        resolved: by default, yes for efficientnet_lite0, no for resnet18)."""
        if self.encoder_pretrained is None:
            return self.encoder == "efficientnet_lite0"
        return self.encoder_pretrained


PRESETS: dict[str, dict[str, Any]] = {
    # what the shipped weights were trained with: 128 px, one epoch of main/train (963 steps of
    # 16) from scratch, 7-16 min per model on 2 CPU cores
    "cpu": {},
    # the thesis' setting, for a GPU: 512 px input, longer schedule
    "paper": {"input_size": 512, "batch_size": 8, "epochs": 40, "lr": 1e-4, "val_every": 2000,
              "val_samples": None, "patience": 6, "workers": 8},
    # a few steps on a tiny dataset: smoke tests
    "tiny": {"batch_size": 4, "epochs": 1, "max_steps": 4, "warmup_steps": 1, "val_every": 2,
             "val_samples": 8, "workers": 0, "log_every": 1},
}

RESUME_KEYS = ("model", "train_split", "val_split", "input_size", "batch_size", "lr", "seed",
               "attention", "discriminator", "boundary", "augment", "weight_decay", "encoder",
               "token_grid", "augment_look", "attention_init")
# what runs saved before a key existed were trained with
RESUME_LEGACY: dict[str, Any] = {"encoder": "resnet18", "token_grid": None,
                                 "augment_look": "standard", "attention_init": "standard"}


def get_train_config(preset: str = "cpu", **overrides: Any) -> TrainConfig:
    """A preset (``cpu`` | ``paper`` | ``tiny``) with overrides; None values are ignored."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; valid presets: {', '.join(PRESETS)}")
    values = {**PRESETS[preset], **{k: v for k, v in overrides.items() if v is not None}}
    return TrainConfig(**values)


def model_config(cfg: TrainConfig) -> dict[str, Any]:
    """The model config overrides of a training config."""
    out: dict[str, Any] = {"input_size": cfg.input_size, "encoder": cfg.encoder,
                           "encoder_pretrained": cfg.pretrained_encoder}
    if get_spec(cfg.model).tokens:
        out["attention"] = cfg.attention
        if cfg.attention_init != "standard":
            out["attention_init"] = cfg.attention_init
        if cfg.token_grid is not None:
            out["token_grid"] = cfg.token_grid
    return out


def init_model(cfg: TrainConfig) -> torch.nn.Module:
    """The model of ``cfg.init_from`` (a checkpoint path) with its weights, in float32, for
    fine-tuning; its class and architecture must be the ones ``cfg`` describes."""
    from indolayout.checkpoints import load_checkpoint

    model, blob = load_checkpoint(cfg.init_from)
    if blob["class"] != cfg.model:
        raise ValueError(f"--init-from {cfg.init_from} holds a {blob['class']!r} model, not "
                         f"{cfg.model!r}; pass --model {blob['class']}")
    want = model_config(cfg)
    have = dict(blob["config"])
    differ = [k for k in want if k != "encoder_pretrained" and k in have and have[k] != want[k]]
    if differ:
        raise ValueError(f"--init-from {cfg.init_from} was built with "
                         f"{ {k: have[k] for k in differ} }, this run asks for "
                         f"{ {k: want[k] for k in differ} }; pass the same options")
    return model.float().train()


def replace(cfg: TrainConfig, **kw: Any) -> TrainConfig:
    """``cfg`` with fields ``kw`` changed (validated again)."""
    return dataclasses.replace(cfg, **kw)
