"""Training the ``depth_rgb`` network: self-supervised by view synthesis (P^2 Net's losses,
:mod:`indolayout.depth.losses`) or supervised on the rendered depth (the upper bound).

The run folder holds ``last.pt`` (a self-describing checkpoint of the ``depth_rgb`` model with
the optimizer state, written every ``checkpoint_minutes`` and at the end: a rerun resumes
from it exactly, at the same step of the same seeded data order), ``log.jsonl`` (losses and
val metrics) and ``summary.json`` (config, code version, final val metrics). No checkpoint is
selected on val: the last one is the result.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from indolayout.checkpoints import read_checkpoint, save_checkpoint, unpack_state
from indolayout.depth.camera import backproject, warp
from indolayout.depth.losses import (
    edge_aware_smoothness,
    log_l1,
    masked_mean,
    photometric_error,
    plane_depth,
)
from indolayout.depth.metrics import DepthMetrics
from indolayout.depth.pairs import DepthFrames, FramePairs, PairRules
from indolayout.models import build_model
from pointnav_env.provenance import code_version, write_json

MODES = ("self", "supervised")
NAME = "depth_rgb"
RUN_ONLY = ("out", "workers", "threads", "val_every", "checkpoint_minutes")  # not the result


@dataclass(frozen=True)
class DepthTrainConfig:
    mode: str = "self"                       # self-supervised | supervised
    data_root: str = "data/indoscene"
    train_split: str = "main/train+nav/train"
    val_split: str = "main/val"
    encoder: str = "efficientnet_lite0"
    encoder_pretrained: bool = True
    input_size: int = 128
    batch_size: int = 12
    max_steps: int = 1500
    lr: float = 2e-4
    weight_decay: float = 1e-4
    warmup_steps: int = 50
    smooth_weight: float = 1e-3              # edge-aware smoothness (Monodepth2's 1e-3)
    planar_weight: float = 0.1               # planar consistency on low-texture superpixels
    min_baseline: float = 0.1                # m: pairs closer than this teach no depth
    seed: int = 0
    workers: int = 1
    threads: int = 2
    val_every: int = 500
    val_frames: int = 200
    checkpoint_minutes: float = 3.0
    out: str = "runs/depth_self"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"unknown mode {self.mode!r}; valid: {', '.join(MODES)}")
        if self.max_steps < 1 or self.batch_size < 1:
            raise ValueError("max_steps and batch_size must be >= 1")


def self_supervised_loss(model: torch.nn.Module, batch: dict[str, torch.Tensor],
                         cfg: DepthTrainConfig) -> tuple[torch.Tensor, dict[str, float]]:
    """(total, parts): keypoint-patch photometric error of the source warped into the
    target with the predicted depth, + smoothness, + planar consistency."""
    hfov = model.config.hfov_deg
    disp = model.disparity(batch["target"])
    depth = model.disparity_to_depth(disp)
    # every keypoint counts, also those the predicted depth sends out of the source view
    # (sampled at the border): excluding them lets the network hide hard pixels by
    # predicting them too near (measured: the median depth collapsed to 0.5 m against 1.7)
    warped, _ = warp(batch["source"], depth, batch["relative"], hfov)
    photo = masked_mean(photometric_error(warped, batch["target"]), batch["keypoints"])
    smooth = edge_aware_smoothness(disp, batch["target"])
    points = backproject(depth, hfov)
    rays = points / points[:, 2:3]
    plane, on_plane = plane_depth(points, rays, batch["planes"])
    planar = masked_mean((depth.clamp_min(1e-3).log() - plane.clamp_min(1e-3).log()).abs(),
                         on_plane)
    total = photo + cfg.smooth_weight * smooth + cfg.planar_weight * planar
    return total, {"photometric": photo.item(), "smoothness": smooth.item(),
                   "planar": planar.item()}


def supervised_loss(model: torch.nn.Module, batch: dict[str, torch.Tensor],
                    cfg: DepthTrainConfig) -> tuple[torch.Tensor, dict[str, float]]:
    """(total, parts): L1 of log depth against the rendered depth."""
    depth = model.predict_depth(batch["target"])
    loss = log_l1(depth, batch["depth"], model.config.max_depth)
    return loss, {"log_l1": loss.item()}


@torch.no_grad()
def evaluate_depth(model: torch.nn.Module, frames: DepthFrames, batch_size: int = 32
                   ) -> dict[str, dict[str, float]]:
    """``{"raw": metrics, "median_scaled": metrics}`` (Table 4.1) of ``model`` on ``frames``."""
    was = model.training
    model.eval()
    raw, scaled = DepthMetrics(), DepthMetrics(median_scaling=True)
    for batch in DataLoader(frames, batch_size=batch_size):
        pred = model.predict_depth(batch["rgb"]).numpy()
        raw.update(pred, batch["depth"].numpy())
        scaled.update(pred, batch["depth"].numpy())
    model.train(was)
    return {"raw": raw.compute(), "median_scaled": scaled.compute()}


def _lr(step: int, cfg: DepthTrainConfig) -> float:
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    t = (step - cfg.warmup_steps) / max(1, cfg.max_steps - cfg.warmup_steps)
    return cfg.lr * 0.5 * (1 + math.cos(math.pi * min(1.0, t)))


def _epoch_order(n: int, seed: int, epoch: int) -> np.ndarray:
    return np.random.default_rng([seed, epoch]).permutation(n)


def _collate(items: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    return {k: torch.stack([it[k] for it in items]) for k in items[0]}


def _resume(out: Path, cfg: DepthTrainConfig, model, optimizer) -> tuple[int, float]:
    """(step, seconds) of ``out/last.pt`` loaded into model and optimizer; (0, 0) if none."""
    path = out / "last.pt"
    if not path.exists():
        return 0, 0.0
    blob = read_checkpoint(path)
    saved, now = blob["meta"].get("depth_train_config", {}), asdict(cfg)
    diff = sorted(k for k in now if k not in RUN_ONLY and saved.get(k) != now[k])
    if diff:
        raise ValueError(f"{path} was trained with another config (differs in {diff}); pass "
                         "the same arguments, or a new --out to start another run")
    model.load_state_dict(unpack_state(blob), strict=True)
    optimizer.load_state_dict(blob["extra_state"]["optimizer"])
    return int(blob["extra_state"]["step"]), float(blob["extra_state"]["seconds"])


def _save(out: Path, cfg: DepthTrainConfig, model, optimizer, step: int, seconds: float,
          metrics: dict[str, Any] | None = None) -> None:
    meta = {"depth_train_config": asdict(cfg), "code_version": code_version(),
            "state": {"step": step, "seconds": seconds}, "val_metrics": metrics or {},
            "train_config": {"encoder": cfg.encoder, "encoder_pretrained": cfg.encoder_pretrained,
                             "data_root": cfg.data_root, "val_split": cfg.val_split,
                             "train_split": cfg.train_split, "input_size": cfg.input_size}}
    save_checkpoint(out / "last.pt", NAME, model, meta=meta,
                    extra_state={"optimizer": optimizer.state_dict(), "step": step,
                                 "seconds": seconds})


def train_depth(cfg: DepthTrainConfig, progress: bool = True) -> dict[str, Any]:
    """Train (or resume) a run; returns its summary (also written to ``out/summary.json``)."""
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    pairs = FramePairs(cfg.data_root, cfg.train_split, PairRules(min_baseline=cfg.min_baseline))
    val = DepthFrames(cfg.data_root, cfg.val_split, max_frames=cfg.val_frames)
    model = build_model(NAME, input_size=cfg.input_size, encoder=cfg.encoder,
                        encoder_pretrained=cfg.encoder_pretrained)
    optimizer = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    step, seconds = _resume(out, cfg, model, optimizer)
    log_path = out / "log.jsonl"
    if log_path.exists():  # drop what was logged after the checkpoint: those steps rerun
        kept = [x for x in log_path.read_text().splitlines()
                if x.strip() and json.loads(x)["step"] <= step]
        log_path.write_text("".join(x + "\n" for x in kept))
    if step:
        print(f"resuming {out} at step {step}")
    loss_fn = self_supervised_loss if cfg.mode == "self" else supervised_loss
    per_epoch = len(pairs) // cfg.batch_size
    if per_epoch == 0:
        raise ValueError(f"{len(pairs)} training pairs are fewer than one batch of "
                         f"{cfg.batch_size}; lower --batch-size or add houses")
    model.train()
    last_save, t_start = time.monotonic(), time.monotonic() - seconds
    bar = tqdm(total=cfg.max_steps, initial=step, desc=f"depth ({cfg.mode})",
               disable=not progress, dynamic_ncols=True)
    log = log_path.open("a")
    metrics: dict[str, Any] = {}
    while step < cfg.max_steps:
        epoch, offset = divmod(step, per_epoch)
        order = _epoch_order(len(pairs), cfg.seed, epoch)[offset * cfg.batch_size:
                                                            per_epoch * cfg.batch_size]
        loader = DataLoader(Subset(pairs, order.tolist()), batch_size=cfg.batch_size,
                            num_workers=cfg.workers, collate_fn=_collate,
                            persistent_workers=False)
        for batch in loader:
            for g in optimizer.param_groups:
                g["lr"] = _lr(step, cfg)
            loss, parts = loss_fn(model, batch, cfg)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            step += 1
            bar.update(1)
            bar.set_postfix(loss=f"{loss.item():.4f}")
            record: dict[str, Any] = {"step": step, "loss": loss.item(), **parts,
                                      "seconds": time.monotonic() - t_start}
            if step % cfg.val_every == 0 or step == cfg.max_steps:
                metrics = evaluate_depth(model, val)
                record["val"] = metrics
                bar.write(f"step {step}: val a1 {metrics['raw']['a1']:.3f} abs_rel "
                          f"{metrics['raw']['abs_rel']:.3f} (median-scaled a1 "
                          f"{metrics['median_scaled']['a1']:.3f})")
            log.write(json.dumps(record) + "\n")
            log.flush()
            if (time.monotonic() - last_save > 60 * cfg.checkpoint_minutes
                    or step == cfg.max_steps):
                _save(out, cfg, model, optimizer, step, time.monotonic() - t_start, metrics)
                last_save = time.monotonic()
            if step >= cfg.max_steps:
                break
    bar.close()
    log.close()
    if not metrics:  # resumed a finished run
        metrics = evaluate_depth(model, val)
    summary = {"config": asdict(cfg), "steps": step, "train_pairs": len(pairs),
               "val_frames": len(val), "seconds": time.monotonic() - t_start,
               "val_metrics": metrics, "code_version": code_version()}
    write_json(out / "summary.json", summary)
    return summary
