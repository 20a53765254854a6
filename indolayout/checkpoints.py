"""Self-describing checkpoints: ``{"format", "class", "config", "state_dict", "meta"}``,
loaded with ``torch.load(..., weights_only=True)`` and rebuilt from their config; written
atomically. A checkpoint of another model, an incompatible config or a corrupt file gives a
clear error."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import torch

from pointnav_env.provenance import write_atomic

FORMAT = "indolayout-checkpoint-v1"

# torch.__version__ (a str subclass) inside recorded provenance: harmless to unpickle
torch.serialization.add_safe_globals([torch.torch_version.TorchVersion])


class CheckpointError(ValueError):
    """A checkpoint cannot be used; the message says why."""


def quantize_int8(w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Symmetric per-output-channel int8 quantization of a weight (out, ...): returns
    (int8 weights, float32 scales (out,)), ``w ~= q * scale``."""
    flat = w.detach().float().reshape(w.shape[0], -1)
    scale = (flat.abs().amax(1) / 127.0).clamp_min(1e-12)
    q = torch.round(flat / scale[:, None]).clamp(-127, 127).to(torch.int8)
    return q.reshape(w.shape), scale


def _pack(state: dict[str, torch.Tensor], precision: str
          ) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
    """(stored state, int8 scales) for ``precision`` "float32" | "float16" | "int8" (int8:
    conv / linear weights, i.e. floating tensors with >= 2 dims and >= 1024 values; the
    rest in float16)."""
    out, scales = {}, {}
    for k, v in state.items():
        v = v.detach().cpu()
        if precision == "int8" and v.is_floating_point() and v.ndim >= 2 and v.numel() >= 1024:
            out[k], scales[k] = quantize_int8(v)
        elif precision in ("float16", "int8") and v.is_floating_point():
            out[k] = v.half()
        else:
            out[k] = v
    return out, scales


def save_checkpoint(path: str | Path, model_name: str, model: torch.nn.Module,
                    meta: dict[str, Any] | None = None, half: bool = False,
                    extra_state: dict[str, Any] | None = None, precision: str | None = None
                    ) -> Path:
    """Write model ``model_name`` (a key of ``indolayout.models.MODELS``) with its config.

    ``precision``: "float32" (default), "float16" (``half=True``) or "int8" (per-channel
    weight quantization, for shipped weights: a quarter of the float32 size);
    ``extra_state`` (optimizer, scheduler, epoch, ...) is kept for resuming."""
    from dataclasses import asdict

    precision = precision or ("float16" if half else "float32")
    if precision not in ("float32", "float16", "int8"):
        raise ValueError(f"precision must be float32, float16 or int8, got {precision!r}")
    state, scales = _pack(model.state_dict(), precision)
    blob = {"format": FORMAT, "class": model_name, "config": asdict(model.config),
            "state_dict": state, "meta": meta or {}, "extra_state": extra_state or {},
            "precision": precision, "int8_scales": scales}
    buf = io.BytesIO()
    torch.save(blob, buf)
    return write_atomic(path, buf.getvalue())


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The raw checkpoint dict, validated."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"checkpoint {str(p)!r} does not exist")
    try:
        blob = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as e:
        raise CheckpointError(f"checkpoint {str(p)!r} is corrupt or not a torch file ({e}); "
                              "re-download or retrain it") from e
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise CheckpointError(f"{str(p)!r} is not an {FORMAT} checkpoint (keys: "
                              f"{sorted(blob)[:6] if isinstance(blob, dict) else type(blob)})")
    return blob


def unpack_state(blob: dict[str, Any]) -> dict[str, torch.Tensor]:
    """The float32 state dict of a checkpoint (dequantizing int8 weights)."""
    scales = blob.get("int8_scales") or {}
    out = {}
    for k, v in blob["state_dict"].items():
        if k in scales:
            shape = (-1,) + (1,) * (v.ndim - 1)
            out[k] = v.float() * scales[k].float().reshape(shape)
        else:
            out[k] = v.float() if v.is_floating_point() else v
    return out


def build_checkpoint_model(blob: dict[str, Any]) -> torch.nn.Module:
    """The (untrained) model a checkpoint dict describes, built from its saved config: fields
    the checkpoint predates take the values it was built with
    (:func:`indolayout.models.config_from_saved`), and the encoder's packaged weights are not
    loaded (the checkpoint's state dict replaces them)."""
    from indolayout.models import MODELS, build_model, config_from_saved

    name = blob["class"]
    if name not in MODELS:
        raise CheckpointError(f"checkpoint holds unknown model {name!r}; known: {list(MODELS)}")
    config = config_from_saved(name, dict(blob["config"]))
    for key in MODELS[name].fixed_config:  # implied by the name, not an override
        config.pop(key, None)
    return build_model(name, load_pretrained=False, **config)


def load_checkpoint(path: str | Path, expect: str | None = None) -> tuple[torch.nn.Module, dict]:
    """Rebuild the model of a checkpoint (float32, eval mode). ``expect`` checks the model
    name. Returns (model, checkpoint dict)."""
    from indolayout.models import MODELS

    blob = read_checkpoint(path)
    name = blob["class"]
    if expect is not None and name != expect:
        raise CheckpointError(f"{str(path)!r} holds a {name!r} model, not {expect!r}")
    if name not in MODELS:
        raise CheckpointError(f"{str(path)!r} holds unknown model {name!r}; known: {list(MODELS)}")
    try:
        model = build_checkpoint_model(blob)
        model.load_state_dict(unpack_state(blob), strict=True)
    except (TypeError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{str(path)!r}: its config or weights do not match model "
                              f"{name!r} ({e})") from e
    return model.eval(), blob
