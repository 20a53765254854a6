"""The layout models by name, one entry each, carrying what every site needs to know about a
model (how it is built, what it is trained on, what its output means), so that no module
switches on the name. Adding a model is one :class:`ModelSpec` here plus its class.

Pure data and torch: importable without the env.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from indolayout.models.baselines import ANSRGB, ANSConfig, OccAnt, OccAntConfig
from indolayout.models.depth_net import DepthRGB, DepthRGBConfig
from indolayout.models.indolayout_net import IndoLayout, IndoLayoutConfig


@dataclass(frozen=True)
class ModelSpec:
    """One layout model.

    name / label: registry key and the name tables print.
    model_class / config_class: built as ``model_class(config_class(**fixed_config, ...))``.
    fixed_config: constructor arguments the name implies (e.g. OccAnt RGBD's depth input);
        never saved as overrides.
    target: the batch key it learns to predict (``"layout"`` amodal, ``"visible"``).
    three_class: logits are 3-class (softmax); otherwise two channels (occupied, explored)
        through sigmoids.
    needs_depth: it also takes the depth projection (B, 2, 128, 128) as input.
    adversarial: trained with IndoLayout's loss (weighted CE + boundary + patch
        discriminator); otherwise two-channel BCE.
    aux_visible: its projection branch is also supervised against the visible map (OccAnt).
    tokens: it has IndoLayout's attention switch and token grid.
    trainer: the command that trains it: ``experiments.train_mapper`` (layout losses) for
        the layout models, ``experiments.train_depth`` (depth losses) for ``depth_rgb``,
        whose layout is the projection of its predicted depth.
    """

    name: str
    label: str
    model_class: type
    config_class: type
    fixed_config: dict[str, Any] = field(default_factory=dict)
    target: str = "layout"
    three_class: bool = False
    needs_depth: bool = False
    adversarial: bool = False
    aux_visible: bool = False
    tokens: bool = False
    trainer: str = "experiments.train_mapper"


MODELS: dict[str, ModelSpec] = {s.name: s for s in (
    ModelSpec("indolayout", "IndoLayout", IndoLayout, IndoLayoutConfig, three_class=True,
              adversarial=True, tokens=True),
    ModelSpec("ans", "ANS RGB", ANSRGB, ANSConfig, target="visible"),
    ModelSpec("occant", "OccAnt RGB", OccAnt, OccAntConfig, aux_visible=True),
    ModelSpec("occant_rgbd", "OccAnt RGBD (uses depth)", OccAnt, OccAntConfig,
              fixed_config={"use_depth": True}, needs_depth=True),
    ModelSpec("depth_rgb", "depth from RGB, projected", DepthRGB, DepthRGBConfig,
              target="visible", three_class=True, trainer="experiments.train_depth"),
)}


def get_spec(name: str) -> ModelSpec:
    """The entry of model ``name``; an unknown name raises with the valid ones."""
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r}; valid models: {', '.join(MODELS)}")
    return MODELS[name]
