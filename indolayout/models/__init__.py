"""Layout models (pure torch: usable on any image, no env needed).

``MODELS`` maps a name to (class, config class); an unknown name raises with the list."""

from __future__ import annotations

from indolayout.models.baselines import ANSRGB, ANSConfig, OccAnt, OccAntConfig, two_channel_to_classes
from indolayout.models.indolayout_net import IndoLayout, IndoLayoutConfig, PatchDiscriminator
from indolayout.models.resnet import ResNet18, load_torchvision_weights

MODELS: dict[str, tuple[type, type]] = {
    "indolayout": (IndoLayout, IndoLayoutConfig),
    "ans": (ANSRGB, ANSConfig),
    "occant": (OccAnt, OccAntConfig),
    "occant_rgbd": (OccAnt, OccAntConfig),
}


def build_model(name: str, **config):
    """A model by name with config overrides, e.g. ``build_model("indolayout", input_size=256)``."""
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r}; valid models: {', '.join(MODELS)}")
    cls, cfg_cls = MODELS[name]
    if name == "occant_rgbd":
        config = {**config, "use_depth": True}
    return cls(cfg_cls(**config))


__all__ = ["ANSRGB", "ANSConfig", "IndoLayout", "IndoLayoutConfig", "MODELS", "OccAnt",
           "OccAntConfig", "PatchDiscriminator", "ResNet18", "build_model",
           "load_torchvision_weights", "two_channel_to_classes"]
