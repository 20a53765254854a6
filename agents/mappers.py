"""Mappers: observation -> egocentric local map as per-class probabilities.

A mapper's ``predict(observation)`` returns (3, 128, 128) float32 probabilities over
(unknown, occupied, free) in the local-map convention (0.025 m cells, agent at the
bottom-centre facing up; ``pointnav_env.conventions``). It needs no env: an observation is a
dict of plain arrays (``rgb`` (H, W, 3) uint8, ``depth`` (H, W) or (H, W, 1) float32 m,
``local_map`` (128, 128) uint8 classes), so a mapper runs on any image too.

=============== ================================== ===========================================
name            observation keys                   what
=============== ================================== ===========================================
``indolayout``  rgb                                IndoLayout (shipped weights or a checkpoint)
``ans``         rgb                                ANS RGB (predicts the visible map only)
``occant``      rgb                                OccAnt RGB
``occant_rgbd`` rgb, depth                         OccAnt RGBD (its projection from depth)
``depth_rgb``   rgb                                depth predicted from RGB, then projected
                                                   (the thesis' rejected route, ch. 4)
``oracle``      local_map                          the env's amodal ground truth, one-hot
``depth``       depth                              geometric depth projection, no learning
``sim_<m>``     local_map                          ground truth corrupted by mapper m's fitted
                                                   error model (m: indolayout, occant, ans)
=============== ================================== ===========================================

The table is :data:`MAPPER_REGISTRY`: one :class:`MapperEntry` per name. Every layout model
of :data:`indolayout.models.MODELS` is a learned mapper; adding a non-learned mapper is one
class with ``name``, ``needs`` and ``predict`` plus one entry::

    MAPPER_REGISTRY["edges"] = MapperEntry("edges", lambda checkpoint=None, **kw: EdgeMapper(),
                                           learned=False, label="Canny edges as walls")
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
import torch

from indolayout.inference import check_rgb, logits_to_probs, predict, projection_from_classes
from indolayout.models import MODELS, get_spec
from indolayout.onnx_backend import BACKENDS, OrtNetwork, load_network, ort_logits
from indolayout.precision import resolve_precision
from indolayout.weights import resolve_checkpoint, shipped_temperature, weights_file
from pointnav_env.conventions import CAMERA_HEIGHT, HFOV_DEG
from pointnav_env.local_maps import visible_local_map


class Mapper(Protocol):
    name: str
    needs: tuple[str, ...]  # observation keys (env sensors) it reads

    def predict(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """(3, 128, 128) float32 probabilities (unknown, occupied, free)."""
        ...


def one_hot(classes: np.ndarray) -> np.ndarray:
    """(128, 128) classes {0, 1, 2} -> (3, 128, 128) float32 one-hot."""
    c = np.asarray(classes)
    if c.ndim != 2:
        raise ValueError(f"a class map must be (H, W), got shape {c.shape}")
    return (np.arange(3)[:, None, None] == c[None]).astype(np.float32)


def _require(observation: dict[str, Any], key: str, mapper: str) -> np.ndarray:
    if key not in observation:
        raise KeyError(f"mapper {mapper!r} needs observation {key!r} (have "
                       f"{sorted(observation)}); add it to the env's sensors")
    return np.asarray(observation[key])


class OracleMapper:
    """The ground-truth amodal local map (the env's ``local_map`` sensor), one-hot."""

    name, needs = "oracle", ("local_map",)

    def predict(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return one_hot(_require(observation, "local_map", self.name))


class DepthMapper:
    """The visible map projected from the depth image (obstacle if 0.2-1.5 m high, free
    if lower, dilated), one-hot: what a depth camera sees, without learning."""

    name, needs = "depth", ("depth",)

    def __init__(self, hfov_deg: float = HFOV_DEG, camera_height: float = CAMERA_HEIGHT) -> None:
        self.hfov_deg, self.camera_height = float(hfov_deg), float(camera_height)

    def classes(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        depth = _require(observation, "depth", self.name)
        depth = depth[..., 0] if depth.ndim == 3 else depth
        return visible_local_map(depth, hfov_deg=self.hfov_deg, camera_height=self.camera_height)

    def predict(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return one_hot(self.classes(observation))


class LearnedMapper:
    """A trained layout model from a checkpoint path or a shipped name; resizes ``rgb`` to
    the model's input (area interpolation) and runs it at ``precision``: "auto" (bf16
    autocast where the CPU / GPU has native bf16, fp32 otherwise), "fp32" or "bf16"; the
    resolved value is :attr:`precision`. ``temperature`` divides the logits before the
    probabilities (:mod:`indolayout.temperature`); None: the shipped weights' fitted
    ``temperature`` when the manifest has one, else 1 (a checkpoint path: 1).

    ``backend``: "torch" (PyTorch eager), "onnxruntime" (the network exported to ONNX once
    and run by ONNX Runtime in fp32, :mod:`indolayout.onnx_backend`; ``precision`` then does
    not apply) or "auto" (whichever runs this model faster on this machine, timed on a few
    frames when the mapper is made); the resolved value is :attr:`backend`."""

    def __init__(self, name_or_path: str | Path, expect: str | None = None,
                 hfov_deg: float = HFOV_DEG, camera_height: float = CAMERA_HEIGHT,
                 device: str = "cpu", precision: str = "auto",
                 temperature: float | None = None, backend: str = "torch") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
        self.model, blob = resolve_checkpoint(name_or_path, expect=expect)
        self.temperature = (shipped_temperature(str(name_or_path)) if temperature is None
                            else float(temperature))
        self.model.to(device)
        self.precision = resolve_precision(precision, device)
        self.name = blob["class"]
        self.source = str(name_or_path)
        self.size = int(self.model.config.input_size)
        self.depth = (DepthMapper(hfov_deg, camera_height) if get_spec(self.name).needs_depth
                      else None)
        self.needs = ("rgb", "depth") if self.depth else ("rgb",)
        self.network: OrtNetwork | None = None
        if backend != "torch":
            if device != "cpu":
                raise ValueError("the onnxruntime backend runs on the CPU; use device='cpu'")
            self.network = load_network(self.name, self.model, weights_file(name_or_path))
        self.backend = backend if backend != "auto" else self._faster_backend()
        if self.backend == "torch":
            self.network = None

    def _faster_backend(self, frames: int = 8) -> str:
        """"torch" or "onnxruntime", whichever predicts a frame faster (median of
        ``frames`` timed runs after two warm-ups)."""
        obs = {"rgb": np.zeros((self.size, self.size, 3), np.uint8),
               "depth": np.full((self.size, self.size), 2.0, np.float32)}
        times = {}
        for backend in ("torch", "onnxruntime"):
            self.backend = backend
            runs = []
            for _ in range(frames + 2):
                t0 = time.perf_counter()
                self.predict(obs)
                runs.append(time.perf_counter() - t0)
            times[backend] = float(np.median(runs[2:]))
        self.backend_seconds = times
        return min(times, key=times.get)

    def _rgb(self, observation: dict[str, np.ndarray]) -> torch.Tensor:
        rgb = _require(observation, "rgb", self.name)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        if rgb.shape[:2] != (self.size, self.size):
            rgb = cv2.resize(rgb, (self.size, self.size), interpolation=cv2.INTER_AREA)
        return torch.from_numpy(rgb).permute(2, 0, 1)[None].float().div_(255.0)

    def predict(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        proj = None
        if self.depth is not None:
            proj = projection_from_classes(torch.from_numpy(
                self.depth.classes(observation).astype(np.int64))[None])
        rgb = self._rgb(observation)
        if self.backend == "torch":
            probs, _ = predict(self.name, self.model, rgb, proj, precision=self.precision,
                               temperature=self.temperature)
            return probs[0].numpy()
        check_rgb(rgb, self.size)
        logits = ort_logits(self.name, self.model, self.network, rgb, proj)
        return logits_to_probs(self.name, logits, self.temperature)[0].numpy()


class ErrorModelMapper:
    """The ground truth corrupted by a mapper's fitted error model
    (:mod:`agents.map_errors`), one-hot: what the render-free ``IndoMapNav-v0`` gives a
    policy, run in the real env (``sim_<mapper>``) to check that the model's maps lead the
    navigator where the mapper's own do."""

    needs = ("local_map",)

    def __init__(self, mapper: str) -> None:
        from agents.map_errors import shipped_error_model

        self.name, self.model = f"sim_{mapper}", shipped_error_model(mapper)

    def predict(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return one_hot(self.model.corrupt_frame(_require(observation, "local_map", self.name)))


@dataclass(frozen=True)
class MapperEntry:
    """One mapper name: ``build(**kw)`` makes it (``checkpoint=`` overrides a learned
    mapper's shipped weights), ``learned`` says whether it runs a trained model, ``needs``
    the observation keys (env sensors) it reads, ``label`` the name tables print."""

    name: str
    build: Callable[..., Mapper]
    learned: bool
    label: str
    needs: tuple[str, ...] = ("rgb",)


def _learned_entry(name: str) -> MapperEntry:
    def build(checkpoint: str | Path | None = None, **kw: Any) -> Mapper:
        return LearnedMapper(checkpoint or name, expect=name, **kw)

    spec = MODELS[name]
    return MapperEntry(name, build, True, spec.label,
                       ("rgb", "depth") if spec.needs_depth else ("rgb",))


MAPPER_REGISTRY: dict[str, MapperEntry] = {
    **{name: _learned_entry(name) for name in MODELS},
    "oracle": MapperEntry("oracle", lambda checkpoint=None, **kw: OracleMapper(), False,
                          "oracle map", OracleMapper.needs),
    "depth": MapperEntry("depth", lambda checkpoint=None, **kw: DepthMapper(**kw), False,
                         "depth projection", DepthMapper.needs),
    **{f"sim_{m}": MapperEntry(f"sim_{m}", lambda checkpoint=None, m=m, **kw:
                               ErrorModelMapper(m), False, f"oracle + {MODELS[m].label} errors",
                               ErrorModelMapper.needs)
       for m in ("indolayout", "occant", "ans")},
}
LEARNED = tuple(n for n, e in MAPPER_REGISTRY.items() if e.learned)
SIMULATED = tuple(n for n in MAPPER_REGISTRY if n.startswith("sim_"))
"""Diagnostics (error models in the real env), not methods: ``--mapper all`` leaves them out."""
MAPPERS = tuple(MAPPER_REGISTRY)


def make_mapper(name: str, checkpoint: str | Path | None = None, **kw: Any) -> Mapper:
    """A mapper by name (see the module table), or from a checkpoint path ending in
    ``.pt``. ``checkpoint`` overrides the shipped weights of a learned mapper."""
    if name.endswith(".pt"):
        return LearnedMapper(name, **kw)
    if name in MAPPER_REGISTRY:
        return MAPPER_REGISTRY[name].build(checkpoint=checkpoint, **kw)
    raise ValueError(f"unknown mapper {name!r}; valid mappers: {', '.join(MAPPERS)} "
                     "(or a checkpoint path ending in .pt)")
