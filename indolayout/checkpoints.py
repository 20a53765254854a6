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


def save_checkpoint(path: str | Path, model_name: str, model: torch.nn.Module,
                    meta: dict[str, Any] | None = None, half: bool = False,
                    extra_state: dict[str, Any] | None = None) -> Path:
    """Write model ``model_name`` (a key of ``indolayout.models.MODELS``) with its config.

    ``half`` stores floating-point tensors in float16 (shipped weights); ``extra_state``
    (optimizer, scheduler, epoch, ...) is kept for resuming."""
    from dataclasses import asdict  # noqa: PLC0415

    state = {k: (v.half() if half and v.is_floating_point() else v).cpu()
             for k, v in model.state_dict().items()}
    blob = {"format": FORMAT, "class": model_name, "config": asdict(model.config),
            "state_dict": state, "meta": meta or {}, "extra_state": extra_state or {}}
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


def load_checkpoint(path: str | Path, expect: str | None = None) -> tuple[torch.nn.Module, dict]:
    """Rebuild the model of a checkpoint (float32, eval mode). ``expect`` checks the model
    name. Returns (model, checkpoint dict)."""
    from indolayout.models import MODELS, build_model  # noqa: PLC0415

    blob = read_checkpoint(path)
    name = blob["class"]
    if expect is not None and name != expect:
        raise CheckpointError(f"{str(path)!r} holds a {name!r} model, not {expect!r}")
    if name not in MODELS:
        raise CheckpointError(f"{str(path)!r} holds unknown model {name!r}; known: {list(MODELS)}")
    config = dict(blob["config"])
    for k, v in config.items():
        if isinstance(v, list):
            config[k] = tuple(v)
    try:
        model = build_model(name, **{k: v for k, v in config.items()
                                     if not (name == "occant_rgbd" and k == "use_depth")})
        state = {k: v.float() if v.is_floating_point() else v for k, v in blob["state_dict"].items()}
        model.load_state_dict(state, strict=True)
    except (TypeError, RuntimeError) as e:
        raise CheckpointError(f"{str(path)!r}: its config or weights do not match model "
                              f"{name!r} ({e})") from e
    return model.eval(), blob
