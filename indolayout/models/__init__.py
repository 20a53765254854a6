"""Layout models (pure torch: usable on any image, no env needed).

``MODELS`` maps a name to its :class:`~indolayout.models.registry.ModelSpec` (class, config
class and what the name implies); an unknown name raises with the list.
``ENCODERS`` lists the RGB encoders every model can use (``encoder=`` in its config)."""

from __future__ import annotations

from typing import Any

from torch import nn

from indolayout.models.baselines import (
    ANSRGB,
    ANSConfig,
    OccAnt,
    OccAntConfig,
    two_channel_to_classes,
)
from indolayout.models.efficientnet_lite import (
    EfficientNetLite0,
    EfficientNetLite0Features,
    load_pretrained,
    pretrained_weights_path,
)
from indolayout.models.encoders import ENCODER_CHANNELS, ENCODERS, build_encoder
from indolayout.models.indolayout_net import IndoLayout, IndoLayoutConfig, PatchDiscriminator
from indolayout.models.registry import MODELS, ModelSpec, get_spec
from indolayout.models.resnet import ResNet18, load_torchvision_weights


def build_model(name: str, *, load_pretrained: bool = True, **config: Any) -> nn.Module:
    """A model by name with config overrides, e.g. ``build_model("indolayout", input_size=256,
    encoder="efficientnet_lite0", encoder_pretrained=True)``. ``load_pretrained=False`` skips
    loading the encoder's packaged weights (for a checkpoint's state dict to follow)."""
    spec = get_spec(name)
    config = {**config, **spec.fixed_config}
    return spec.model_class(spec.config_class(**config), load_pretrained=load_pretrained)


def config_from_saved(name: str, saved: dict[str, Any]) -> dict[str, Any]:
    """A model config saved in a checkpoint -> constructor arguments: lists become tuples and
    fields the checkpoint predates get the values it was built with (the config class's
    ``saved_defaults``, e.g. IndoLayout's 2 x 2 token grid at 128 px), not today's defaults."""
    cfg_cls = get_spec(name).config_class
    values = {**cfg_cls.saved_defaults(saved), **saved}
    return {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}


__all__ = ["ANSRGB", "ANSConfig", "ENCODERS", "ENCODER_CHANNELS", "EfficientNetLite0",
           "EfficientNetLite0Features", "IndoLayout", "IndoLayoutConfig", "MODELS", "OccAnt",
           "ModelSpec", "OccAntConfig", "PatchDiscriminator", "ResNet18", "build_encoder",
           "build_model", "config_from_saved", "get_spec", "load_pretrained",
           "load_torchvision_weights", "pretrained_weights_path", "two_channel_to_classes"]
