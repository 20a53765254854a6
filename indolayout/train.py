"""Train a layout model on the IndoScene-style dataset.

    python -m experiments.train_mapper --model indolayout --preset cpu --out runs/indolayout

Seeded; AdamW with linear warm-up and cosine decay; autocast at ``precision`` ("auto": bf16
where the hardware computes it natively, fp32 otherwise; ``indolayout.precision``) and
channels_last on CPU; the RGB encoder by name (``encoder``: ResNet-18 from scratch or the
ImageNet-pretrained EfficientNet-Lite0);
validation on the training source's val split every ``val_every`` steps with early stopping
on its mean IoU (against the model's own target: the visible map for ANS, the amodal layout
otherwise); CSV (``log_train.csv``, ``log_val.csv``) and TensorBoard (``tb/``) logs; ``last.pt``
(everything needed
to resume, written atomically every ``checkpoint_minutes``, at each validation and on Ctrl-C)
and ``best.pt``. Re-running the same command resumes from ``last.pt``: the batch order is a
function of (seed, epoch), so a resumed run continues exactly where it stopped.

Multi-GPU (optional, never needed here): ``torchrun --nproc_per_node N -m
experiments.train_mapper ...`` runs PyTorch DDP; each rank takes every N-th sample of the
epoch's permutation and rank 0 validates, logs and writes checkpoints.
"""

from __future__ import annotations

import csv
import json
import math
import signal
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader
from tqdm import tqdm

from indolayout import distributed as dist_utils
from indolayout.checkpoints import (
    build_checkpoint_model,
    read_checkpoint,
    save_checkpoint,
    unpack_state,
)
from indolayout.data.dataset import AUGMENTS, IndoSceneDataset, dataset_hash
from indolayout.evaluate import evaluate_model
from indolayout.models import PatchDiscriminator, build_model, get_spec, load_torchvision_weights
from indolayout.objectives import discriminator_step, generator_terms, target_key
from indolayout.precision import autocast_context, resolve_precision
from indolayout.train_config import (
    PRESETS,
    RESUME_KEYS,
    RESUME_LEGACY,
    TrainConfig,
    get_train_config,
    init_model,
    model_config,
    replace,
)
from pointnav_env.provenance import provenance, write_json


def lr_factor(step: int, total: int, warmup: int) -> float:
    """Linear warm-up over ``warmup`` steps, then cosine decay to 5 % at ``total``."""
    if step < warmup:
        return (step + 1) / max(warmup, 1)
    t = min(1.0, (step - warmup) / max(total - warmup, 1))
    return 0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * t))


@dataclass
class TrainState:
    step: int = 0
    epoch: int = 0
    pos: int = 0            # samples of this epoch's permutation already used (this rank)
    best: float = -1.0
    best_step: int = -1
    bad_evals: int = 0
    stopped_early: bool = False
    seconds: float = 0.0


class Trainer:
    """One training run in ``out``; :meth:`run` trains (resuming when ``last.pt`` exists)."""

    def __init__(self, cfg: TrainConfig, out: str | Path, progress: bool = True,
                 resume: bool = True) -> None:
        self.cfg, self.out, self.progress = cfg, Path(out), progress
        self.rank, self.world, self.device = dist_utils.setup()
        torch.manual_seed(cfg.seed)
        self.train_ds = IndoSceneDataset(cfg.data_root, cfg.train_split,
                                         image_size=cfg.input_size, augment=cfg.augment,
                                         seed=cfg.seed,
                                         augment_params=AUGMENTS[cfg.augment_look])
        self.val_ds = IndoSceneDataset(cfg.data_root, cfg.val_split, image_size=cfg.input_size)
        self.precision = resolve_precision(cfg.precision, self.device)
        last = self.out / "last.pt"
        resume_blob = read_checkpoint(last) if resume and last.exists() else None
        if resume_blob is not None:  # the run's own architecture (also when it predates a field)
            self._check_resumable(last, resume_blob)
            self.model = build_checkpoint_model(resume_blob).to(self.device)
        elif cfg.init_from:
            self.model = init_model(cfg).to(self.device)
        else:
            self.model = build_model(cfg.model, **model_config(cfg)).to(self.device)
            if cfg.encoder_weights:
                load_torchvision_weights(_encoder(self.model), cfg.encoder_weights)
        if cfg.channels_last:
            self.model = self.model.to(memory_format=torch.channels_last)
        self.disc = (PatchDiscriminator().to(self.device)
                     if get_spec(cfg.model).adversarial and cfg.discriminator else None)
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=cfg.lr,
                                     weight_decay=cfg.weight_decay)
        self.disc_opt = (torch.optim.Adam(self.disc.parameters(), lr=cfg.disc_lr,
                                          betas=(0.5, 0.999)) if self.disc else None)
        per_epoch = len(self.train_ds) // (cfg.batch_size * self.world)
        if per_epoch == 0:
            raise ValueError(f"{cfg.train_split} has {len(self.train_ds)} samples, fewer than "
                             f"one batch of {cfg.batch_size} per rank; lower --batch-size")
        self.total_steps = per_epoch * cfg.epochs
        if cfg.max_steps is not None:
            self.total_steps = min(self.total_steps, cfg.max_steps)
        self.sched = torch.optim.lr_scheduler.LambdaLR(
            self.opt, lambda s: lr_factor(s, self.total_steps, cfg.warmup_steps))
        self.state = TrainState()
        self.net = dist_utils.wrap(self.model, self.device)
        self.dnet = dist_utils.wrap(self.disc, self.device) if self.disc else None
        self.data_hash = dataset_hash(self.train_ds)
        if resume_blob is not None:
            self._resume(last, resume_blob)
        self._interrupted = False
        self._last_save = time.monotonic()

    # checkpoints -------------------------------------------------------------------------
    def _meta(self) -> dict[str, Any]:
        return {"train_config": asdict(self.cfg), "state": asdict(self.state),
                "dataset_hash": self.data_hash, "total_steps": self.total_steps,
                "precision": self.precision,
                **provenance(asdict(self.cfg))}

    def save(self, name: str = "last.pt", half: bool = False, with_optim: bool = True) -> Path:
        extra: dict[str, Any] = {}
        if with_optim:
            extra = {"optimizer": self.opt.state_dict(), "scheduler": self.sched.state_dict(),
                     "torch_rng": torch.get_rng_state()}
            if self.disc is not None:
                extra["disc"] = self.disc.state_dict()
                extra["disc_optimizer"] = self.disc_opt.state_dict()
        return save_checkpoint(self.out / name, self.cfg.model, self.model, self._meta(),
                               half=half, extra_state=extra)

    def _check_resumable(self, path: Path, blob: dict[str, Any]) -> None:
        old = blob["meta"].get("train_config", {})
        diff = {k: (old.get(k, RESUME_LEGACY.get(k)), getattr(self.cfg, k)) for k in RESUME_KEYS
                if old.get(k, RESUME_LEGACY.get(k)) != getattr(self.cfg, k)}
        if diff:
            raise ValueError(f"{path} was trained with a different config {diff}; use another "
                             "--out folder or --fresh to start over")

    def _resume(self, path: Path, blob: dict[str, Any]) -> None:
        self.model.load_state_dict(unpack_state(blob))
        ex = blob["extra_state"]
        self.opt.load_state_dict(ex["optimizer"])
        self.sched.load_state_dict(ex["scheduler"])
        torch.set_rng_state(ex["torch_rng"])
        if self.disc is not None:
            self.disc.load_state_dict(ex["disc"])
            self.disc_opt.load_state_dict(ex["disc_optimizer"])
        self.state = TrainState(**blob["meta"]["state"])
        if self.rank == 0:
            print(f"resuming {path} at step {self.state.step} (epoch {self.state.epoch})")

    # logging -----------------------------------------------------------------------------
    def _log(self, row: dict[str, Any]) -> None:
        if self.rank != 0:
            return
        path = self.out / f"log_{row['kind']}.csv"  # one header per kind of row
        new = not path.exists()
        # a run resumed from older code keeps its file's columns (new ones are dropped)
        fields = list(row) if new else path.open().readline().strip().split(",")
        with path.open("a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow(row)
        if self._tb is not None:
            for k, v in row.items():
                if isinstance(v, (int, float)) and k not in ("step", "epoch"):
                    self._tb.add_scalar(f"{row['kind']}/{k}", v, row["step"])

    # loop --------------------------------------------------------------------------------
    def _epoch_batches(self, epoch: int) -> list[list[int]]:
        perm = np.random.default_rng([self.cfg.seed, epoch]).permutation(len(self.train_ds))
        mine = perm[self.rank::self.world]
        bs = self.cfg.batch_size
        n = len(mine) // bs * bs
        start = self.state.pos if epoch == self.state.epoch else 0
        return [mine[i:i + bs].tolist() for i in range(start, n, bs)]

    def _train_step(self, batch: dict[str, Any]) -> dict[str, float]:
        self.opt.zero_grad(set_to_none=True)
        with autocast_context(self.device, self.precision):
            loss, terms, logits = generator_terms(self.cfg.model, self.net, batch, self.device,
                                                  self.dnet, self.cfg.boundary,
                                                  self.cfg.channels_last)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.model.parameters(), 5.0)
        self.opt.step()
        self.sched.step()
        if self.dnet is not None:
            with autocast_context(self.device, self.precision):
                terms["disc"] = discriminator_step(self.dnet, self.disc_opt, logits,
                                                   batch["layout"].to(self.device))
        if not math.isfinite(terms["total"]):
            raise FloatingPointError(f"loss became {terms['total']} at step {self.state.step}; "
                                     "lower --lr or use --precision fp32")
        return terms

    def validate(self) -> float:
        """Validate on ``val_samples`` of the val split, log, checkpoint, update early
        stopping; returns the mean IoU."""
        stop = torch.zeros(1)
        score = float("nan")
        if self.rank == 0:
            res = evaluate_model(self.cfg.model, self.model, self.val_ds,
                                 target=target_key(self.cfg.model),
                                 max_samples=self.cfg.val_samples,
                                 bf16=self.precision == "bf16",
                                 progress=self.progress, desc="val")
            m = res["metrics"]
            score = m["iou_mean"]
            self._log({"kind": "val", "step": self.state.step, "epoch": self.state.epoch,
                       **{k: v for k, v in m.items() if k != "samples"},
                       "seconds": round(self.state.seconds, 1)})
            if score > self.state.best:
                self.state.best, self.state.best_step, self.state.bad_evals = (
                    score, self.state.step, 0)
                self.save("best.pt", with_optim=False)
            else:
                self.state.bad_evals += 1
            self.save("last.pt")
            self._last_save = time.monotonic()
            stop[0] = float(self.state.bad_evals >= self.cfg.patience)
        stop = dist_utils.broadcast(stop)
        if stop.item():
            self.state.stopped_early = True
        return score

    def run(self) -> dict[str, Any]:
        """Train to ``total_steps`` (or early stop); returns the summary (also written to
        ``summary.json``)."""
        self.out.mkdir(parents=True, exist_ok=True)
        self._tb = _tensorboard(self.out / "tb") if self.rank == 0 else None
        if self.rank == 0:
            write_json(self.out / "config.json", {"train_config": asdict(self.cfg),
                                                  "model_config": asdict(self.model.config),
                                                  "precision": self.precision,
                                                  "dataset_hash": self.data_hash,
                                                  **provenance(asdict(self.cfg))})
        old = signal.signal(signal.SIGINT, self._on_interrupt)
        try:
            self._loop()
        finally:
            signal.signal(signal.SIGINT, old)
            if self._tb is not None:
                self._tb.close()
        if self._interrupted:
            raise KeyboardInterrupt(f"interrupted at step {self.state.step}; saved "
                                    f"{self.out / 'last.pt'}; rerun the command to resume")
        return self._finish()

    def _on_interrupt(self, *_: Any) -> None:
        self._interrupted = True

    def _loop(self) -> None:
        cfg, st = self.cfg, self.state
        bar = tqdm(total=self.total_steps, initial=st.step, desc=f"train {cfg.model}",
                   disable=not self.progress or self.rank != 0, dynamic_ncols=True)
        t0 = time.monotonic() - st.seconds
        # train mode (batch-norm statistics follow the batches): a model loaded from a
        # checkpoint (--init-from) arrives in eval mode, and validation restores the mode
        self.model.train()
        if self.disc is not None:
            self.disc.train()
        while st.step < self.total_steps and not st.stopped_early and st.epoch < cfg.epochs:
            self.train_ds.set_epoch(st.epoch)
            loader = DataLoader(self.train_ds, batch_sampler=self._epoch_batches(st.epoch),
                                num_workers=cfg.workers, prefetch_factor=4 if cfg.workers else None)
            for batch in loader:
                terms = self._train_step(batch)
                st.step += 1
                st.pos += cfg.batch_size
                st.seconds = time.monotonic() - t0
                bar.update(1)
                bar.set_postfix(loss=f"{terms['total']:.3f}", best=f"{st.best:.3f}")
                if st.step % cfg.log_every == 0:
                    self._log({"kind": "train", "step": st.step, "epoch": st.epoch,
                               "lr": self.sched.get_last_lr()[0], **terms})
                if st.step % cfg.val_every == 0 or st.step == self.total_steps:
                    self.validate()
                elif time.monotonic() - self._last_save > 60 * cfg.checkpoint_minutes:
                    self._save_rank0()
                if self._interrupted or st.stopped_early or st.step >= self.total_steps:
                    break
            if self._interrupted:
                self._save_rank0()
                break
            if st.step < self.total_steps and not st.stopped_early:
                st.epoch, st.pos = st.epoch + 1, 0
        bar.close()

    def _save_rank0(self) -> None:
        if self.rank == 0:
            self.save("last.pt")
            self._last_save = time.monotonic()

    def _finish(self) -> dict[str, Any]:
        summary = {"steps": self.state.step, "epochs_started": self.state.epoch + 1,
                   "best_val_iou_mean": self.state.best, "best_step": self.state.best_step,
                   "stopped_early": self.state.stopped_early,
                   "train_seconds": round(self.state.seconds, 1),
                   "train_samples": len(self.train_ds), "dataset_hash": self.data_hash,
                   "precision": self.precision,
                   "rank": self.rank, "world_size": self.world}
        if self.rank == 0:
            write_json(self.out / "summary.json", {**summary, **provenance(asdict(self.cfg))})
        dist_utils.cleanup()
        return summary


def _encoder(model: torch.nn.Module) -> torch.nn.Module:
    """The RGB encoder of a model (IndoLayout, ANS: ``encoder``; OccAnt RGBD: ``rgb``;
    OccAnt RGB: its ANS branch's)."""
    for attr in ("encoder", "rgb"):
        if getattr(model, attr, None) is not None:
            return getattr(model, attr)
    return model.ans.encoder


def _tensorboard(folder: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter  # lazy import: optional
    except ImportError:
        print("tensorboard is not installed; logging to the CSV files only "
              "(pip install tensorboard)")
        return None
    return SummaryWriter(str(folder))


def train(cfg: TrainConfig, out: str | Path, progress: bool = True, resume: bool = True
          ) -> dict[str, Any]:
    """Train (or resume) a run in ``out``; returns its summary."""
    return Trainer(cfg, out, progress=progress, resume=resume).run()


def read_summary(out: str | Path) -> dict[str, Any]:
    return json.loads((Path(out) / "summary.json").read_text())


__all__ = ["PRESETS", "RESUME_KEYS", "RESUME_LEGACY", "TrainConfig", "TrainState", "Trainer",
           "dataset_hash", "get_train_config", "init_model", "lr_factor", "model_config",
           "read_summary", "replace", "train"]
