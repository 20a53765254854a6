"""Shipped mapper weights: int8-weight checkpoints in ``indolayout/weights/`` with a
``manifest.json`` recording, per model, the exact training command, its config, the dataset
manifest hash, the code version, the val metrics and the file's sha256.

    from indolayout.weights import load_mapper
    model = load_mapper("indolayout")          # eval mode, float32, CPU

:func:`resolve_checkpoint` accepts a shipped name or a checkpoint path.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from indolayout.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from pointnav_env.hashing import file_sha256
from pointnav_env.provenance import code_version, write_json

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
MANIFEST = WEIGHTS_DIR / "manifest.json"


def read_manifest(folder: Path = WEIGHTS_DIR) -> dict[str, dict[str, Any]]:
    """``{name: entry}`` of the shipped weights (empty when none are shipped)."""
    path = folder / "manifest.json"
    return json.loads(path.read_text())["weights"] if path.exists() else {}


_sha256 = file_sha256


def shipped_path(name: str, folder: Path = WEIGHTS_DIR, verify: bool = True) -> Path:
    """The file of shipped weights ``name``; checks its sha256 against the manifest."""
    manifest = read_manifest(folder)
    if name not in manifest:
        have = ", ".join(manifest) or "none"
        raise KeyError(f"no shipped weights named {name!r} (shipped: {have}); train them with "
                       f"`python -m experiments.train_mapper --model {name} --ship {name}` or "
                       "pass a checkpoint path")
    entry = manifest[name]
    path = folder / entry["file"]
    if not path.exists():
        raise FileNotFoundError(f"{path} is listed in {folder / 'manifest.json'} but missing; "
                                "reinstall the package or retrain and --ship it")
    if verify and _sha256(path) != entry["sha256"]:
        raise CheckpointError(f"{path} does not match its sha256 in the manifest (corrupt or "
                              "replaced); reinstall the package or retrain and --ship it")
    return path


def weights_file(name_or_path: str | Path, folder: Path = WEIGHTS_DIR) -> Path:
    """The file of a checkpoint path (``.pt``, or any existing file) or of a shipped name."""
    p = Path(name_or_path)
    if p.suffix == ".pt" or p.is_file():
        return p
    return shipped_path(str(name_or_path), folder)


def resolve_checkpoint(name_or_path: str | Path, expect: str | None = None,
                       folder: Path = WEIGHTS_DIR) -> tuple[torch.nn.Module, dict[str, Any]]:
    """(model in eval mode, checkpoint dict) from a path, or from a shipped name."""
    return load_checkpoint(weights_file(name_or_path, folder), expect=expect)


def load_mapper(name: str, device: str | torch.device = "cpu", folder: Path = WEIGHTS_DIR
                ) -> torch.nn.Module:
    """The shipped model ``name`` (``indolayout``, ``ans``, ``occant``, ``occant_rgbd``) in
    eval mode on ``device``."""
    model, blob = resolve_checkpoint(name, folder=folder)
    if name != blob["class"] and not name.startswith(blob["class"] + "_"):
        raise CheckpointError(f"shipped weights {name!r} hold a {blob['class']!r} model")
    return model.to(device)


def ship(best: str | Path, name: str, command: str, val_metrics: dict[str, Any] | None = None,
         folder: Path = WEIGHTS_DIR, precision: str = "int8") -> dict[str, Any]:
    """Copy checkpoint ``best`` (a training run's ``best.pt``) to ``folder/<name>.pt`` at
    ``precision`` (int8 weights by default: the four mappers fit in ~65 MB) and record it in
    the manifest; returns the manifest entry."""
    model, blob = load_checkpoint(best)
    if name != blob["class"] and not name.startswith(blob["class"] + "_"):
        raise CheckpointError(f"{best} holds a {blob['class']!r} model; ship it as that name "
                              f"(or a variant of it, {blob['class']}_<variant>)")
    meta = blob["meta"]
    path = save_checkpoint(folder / f"{name}.pt", blob["class"], model, meta=meta,
                           precision=precision)
    entry = {"file": path.name, "sha256": _sha256(path), "precision": precision,
             "megabytes": round(path.stat().st_size / 2 ** 20, 2), "command": command,
             "train_config": meta.get("train_config"), "dataset_hash": meta.get("dataset_hash"),
             "trained_code_version": meta.get("code_version"),
             "shipped_code_version": code_version(),
             "steps": meta.get("state", {}).get("step"),
             "train_seconds": meta.get("state", {}).get("seconds"),
             "best_val_iou_mean_during_training": meta.get("state", {}).get("best"),
             "val_metrics": val_metrics or {},
             "pretrained_encoder": _pretrained_encoder(meta.get("train_config") or {})}
    manifest = read_manifest(folder)
    manifest[name] = entry
    write_json(folder / "manifest.json", {"format": "indolayout-weights-v1", "weights": manifest})
    return entry


def _pretrained_encoder(cfg: dict[str, Any]) -> bool:
    """Whether a run's encoder started from ImageNet weights: a local ResNet-18 file, or the
    packaged EfficientNet-Lite0 weights (its default unless --no-encoder-pretrained)."""
    if cfg.get("encoder_weights"):
        return True
    return cfg.get("encoder") == "efficientnet_lite0" and cfg.get("encoder_pretrained") is not False


def shipped_temperature(name: str, folder: Path = WEIGHTS_DIR) -> float:
    """The temperature fitted for shipped weights ``name`` (manifest field ``temperature``,
    :mod:`indolayout.temperature`); 1.0 when none was fitted or ``name`` is not shipped."""
    entry = read_manifest(folder).get(name, {}) if not name.endswith(".pt") else {}
    return float(entry.get("temperature", {}).get("value", 1.0))


def update_entry(name: str, folder: Path = WEIGHTS_DIR, **fields: Any) -> dict[str, Any]:
    """Add ``fields`` to the manifest entry of ``name``; returns the entry."""
    manifest = read_manifest(folder)
    manifest[name].update(fields)
    write_json(folder / "manifest.json", {"format": "indolayout-weights-v1", "weights": manifest})
    return manifest[name]
