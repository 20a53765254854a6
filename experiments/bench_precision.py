"""fp32 against bf16 autocast on this machine's CPU, side by side in one run, one torch thread.

``python -m experiments.bench_precision [--repeats 25] [--train-steps 5] [--out
results/bench_precision.json]``

* ``inference``: batch-1 ``indolayout.inference.predict`` (what ``LearnedMapper`` runs: input
  checks, forward, 3-class probabilities) of each of the four shipped mappers at 128 px.
* ``training``: one IndoLayout training step at batch 8, 128 px, as ``indolayout.train`` takes
  it (channels_last, generator loss with the patch discriminator, backward, clipping, AdamW,
  the discriminator's update), for the shipped architecture and the new default ones.
* ``architectures``: parameters and batch-1 forward time of IndoLayout with the old (2 x 2,
  the shipped weights) and the new (8 x 8) token grid with each encoder, beside OccAnt RGB.

Every model and precision takes its turn within each round (so a slow phase of a shared
machine hits them alike); medians over the rounds. Untrained weights (except the shipped
mappers): speed does not depend on them. The CPU's model name and flags line are recorded,
with what ``--precision auto`` resolves to here.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from indolayout.inference import predict
from indolayout.models import PatchDiscriminator, build_model, get_spec
from indolayout.models.indolayout_net import LEGACY_DECODER_CHANNELS
from indolayout.objectives import discriminator_step, generator_terms
from indolayout.precision import (
    autocast_context,
    cpu_description,
    cpu_has_native_bf16,
    resolve_precision,
)
from indolayout.weights import load_mapper
from pointnav_env.provenance import provenance, write_json

MODES = ("fp32", "bf16")
SHIPPED = ("indolayout", "ans", "occant", "occant_rgbd")
# the shipped IndoLayout's architecture (checkpoints saved before token_grid existed)
LEGACY_INDOLAYOUT: dict[str, Any] = {"token_grid": 2, "decoder_channels": LEGACY_DECODER_CHANNELS}
ARCHITECTURES: dict[str, tuple[str, dict[str, Any]]] = {
    "indolayout_grid2_resnet18 (shipped)": ("indolayout", dict(LEGACY_INDOLAYOUT)),
    "indolayout_grid2_efficientnet_lite0": ("indolayout", {**LEGACY_INDOLAYOUT,
                                                           "encoder": "efficientnet_lite0"}),
    "indolayout_grid8_resnet18 (new default)": ("indolayout", {}),
    "indolayout_grid8_efficientnet_lite0": ("indolayout", {"encoder": "efficientnet_lite0"}),
    "occant_rgb_resnet18 (shipped)": ("occant", {}),
    "occant_rgb_efficientnet_lite0": ("occant", {"encoder": "efficientnet_lite0"}),
}
TRAIN_MODELS = ("indolayout_grid2_resnet18 (shipped)", "indolayout_grid8_resnet18 (new default)",
                "indolayout_grid8_efficientnet_lite0")


def _params(model: torch.nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def _rounds(jobs: dict[Any, Callable[[], Any]], repeats: int, warmup: int
            ) -> dict[Any, list[float]]:
    """Run every job once per round (warm-up rounds untimed); milliseconds per job."""
    times: dict[str, list[float]] = {k: [] for k in jobs}
    for r in range(warmup + repeats):
        for k, job in jobs.items():
            t0 = time.perf_counter()
            job()
            if r >= warmup:
                times[k].append(1000 * (time.perf_counter() - t0))
    return times


def _summary(ms: list[float]) -> dict[str, float]:
    q = statistics.quantiles(ms, n=10) if len(ms) > 1 else [ms[0]] * 9
    return {"median_ms": round(statistics.median(ms), 2), "p10_ms": round(q[0], 2),
            "p90_ms": round(q[-1], 2), "n": len(ms)}


def bench_inference(repeats: int, warmup: int) -> list[dict[str, Any]]:
    """Batch-1 ``predict`` of the shipped mappers in each precision."""
    rgb = torch.rand(1, 3, 128, 128)
    proj = torch.rand(1, 2, 128, 128).round()
    models = {n: load_mapper(n) for n in SHIPPED}
    jobs = {(n, mode): (lambda n=n, mode=mode: predict(
                n, models[n], rgb, proj if get_spec(n).needs_depth else None, precision=mode))
            for n in SHIPPED for mode in MODES}
    times = _rounds(jobs, repeats, warmup)
    return [{"model": n, "precision": mode, **_summary(times[(n, mode)])} for n, mode in jobs]


def _train_step(name: str, model: torch.nn.Module, disc: torch.nn.Module,
                opt: torch.optim.Optimizer, disc_opt: torch.optim.Optimizer,
                batch: dict[str, torch.Tensor], mode: str) -> None:
    opt.zero_grad(set_to_none=True)
    with autocast_context("cpu", mode):
        loss, _, logits = generator_terms(name, model, batch, torch.device("cpu"), disc, True, True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
    opt.step()
    with autocast_context("cpu", mode):
        discriminator_step(disc, disc_opt, logits, batch["layout"])


def bench_training(steps: int, warmup: int, batch_size: int = 8) -> list[dict[str, Any]]:
    """One IndoLayout training step (batch ``batch_size``, 128 px) in each precision."""
    g = torch.Generator().manual_seed(0)
    layout = torch.randint(0, 3, (batch_size, 128, 128), generator=g)
    batch = {"rgb": torch.rand(batch_size, 3, 128, 128, generator=g), "layout": layout,
             "visible": torch.where(layout.bool() & (torch.rand(layout.shape, generator=g) > 0.3),
                                    layout, 0)}
    jobs = {}
    for arch in TRAIN_MODELS:
        name, cfg = ARCHITECTURES[arch]
        for mode in MODES:
            torch.manual_seed(0)
            model = build_model(name, **cfg).train().to(memory_format=torch.channels_last)
            disc = PatchDiscriminator().train()
            opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
            disc_opt = torch.optim.Adam(disc.parameters(), lr=1e-4, betas=(0.5, 0.999))
            jobs[(arch, mode)] = (lambda a=(name, model, disc, opt, disc_opt, batch, mode):
                                  _train_step(*a))
    times = _rounds(jobs, steps, warmup)
    return [{"model": arch, "precision": mode, "batch": batch_size, "input": 128,
             **_summary(times[(arch, mode)])} for arch, mode in jobs]


def bench_architectures(repeats: int, warmup: int) -> list[dict[str, Any]]:
    """Parameters and batch-1 forward time (no_grad, eval) of each architecture."""
    rgb = torch.rand(1, 3, 128, 128)
    nets = {arch: build_model(name, **cfg).eval() for arch, (name, cfg) in ARCHITECTURES.items()}

    def run(arch: str, mode: str) -> None:
        with torch.no_grad(), autocast_context("cpu", mode):
            nets[arch](rgb)

    jobs = {(a, m): (lambda a=a, m=m: run(a, m)) for a in nets for m in MODES}
    times = _rounds(jobs, repeats, warmup)
    rows = []
    for arch, net in nets.items():
        cfg = net.config
        grid = getattr(cfg, "token_grid", None)
        row = {"model": arch, "params": _params(net), "encoder": cfg.encoder,
               "tokens": f"{grid}x{grid}" if grid else None}
        for mode in MODES:
            row[f"{mode}_median_ms"] = _summary(times[(arch, mode)])["median_ms"]
        rows.append(row)
    return rows


def _speedups(rows: list[dict[str, Any]]) -> dict[str, float]:
    by = {(r["model"], r["precision"]): r["median_ms"] for r in rows}
    return {m: round(by[(m, "fp32")] / by[(m, "bf16")], 2) for m, p in by if p == "fp32"}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=25, help="timed rounds of each forward")
    p.add_argument("--train-steps", type=int, default=5, help="timed training steps of each")
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default="results/bench_precision.json")
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    t0 = time.perf_counter()
    cpu = cpu_description()
    print(f"CPU: {cpu['model_name'] or 'unknown'}; native bf16: {cpu_has_native_bf16()}; "
          f"--precision auto -> {resolve_precision('auto')}; torch threads: {a.threads}")
    inference = bench_inference(a.repeats, a.warmup)
    print("\nbatch-1 predict at 128 px (ms, median)   fp32     bf16   fp32/bf16")
    sp = _speedups(inference)
    by = {(r["model"], r["precision"]): r["median_ms"] for r in inference}
    for m in SHIPPED:
        print(f"  {m:<38} {by[(m, 'fp32')]:7.1f}  {by[(m, 'bf16')]:7.1f}   {sp[m]:.2f}x")
    training = bench_training(a.train_steps, 1)
    print("\ntraining step, batch 8, 128 px (ms)      fp32     bf16   fp32/bf16")
    sp_t = _speedups(training)
    by = {(r["model"], r["precision"]): r["median_ms"] for r in training}
    for m in TRAIN_MODELS:
        print(f"  {m:<38} {by[(m, 'fp32')]:7.0f}  {by[(m, 'bf16')]:7.0f}   {sp_t[m]:.2f}x")
    arch = bench_architectures(a.repeats, a.warmup)
    print("\nbatch-1 forward at 128 px             params      fp32 ms   bf16 ms")
    for r in arch:
        print(f"  {r['model']:<38} {r['params'] / 1e6:6.2f} M  {r['fp32_median_ms']:8.1f}  "
              f"{r['bf16_median_ms']:8.1f}")
    seconds = round(time.perf_counter() - t0, 1)
    out = {"cpu": cpu, "native_bf16": cpu_has_native_bf16(),
           "auto_resolves_to": resolve_precision("auto"), "torch": torch.__version__,
           "threads": a.threads, "seconds": seconds,
           "inference": inference, "inference_speedup_fp32_over_bf16": sp,
           "training": training, "training_speedup_fp32_over_bf16": sp_t,
           "architectures": arch, **provenance(vars(a))}
    path = write_json(Path(a.out), out)
    print(f"\n{seconds:.0f} s; wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
