"""int8 against fp32 under ONNX Runtime, for speed and layout mIoU, per shipped mapper.

    python -m experiments.int8_onnx [--mappers indolayout,ans,occant]
        [--calibration-split main/select] [--calibration-frames 64]
        [--split main/val] [--max-samples 400] [--frames 30] [--rounds 3] [--out results/int8]

For each mapper: the fp32 export, its dynamic and its static (QDQ, min-max calibrated on
``--calibration-frames`` frames of ``--calibration-split``, a split of *train* houses) int8
versions (:mod:`indolayout.onnx_int8`); ms per frame at batch 1 and one thread (interleaved
rounds, median), and mIoU on the ``--split`` frames (``--max-samples`` spread over every house),
all in one run. The rule the issue set: an int8 version is worth shipping if it is faster than
fp32 and its mIoU is within 0.3 points of fp32's; the table says which one, if any, passes.
Writes ``int8.json`` (config, code version, machine) and ``int8.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Subset
from tqdm import tqdm

from experiments.bench_inference import time_round
from indolayout.onnx_int8 import CALIBRATIONS
from pointnav_env.provenance import provenance, write_atomic, write_json

VARIANTS = ("fp32", "int8 dynamic", "int8 static")
MIOU_TOLERANCE = 0.3  # points (%)


def calibration_indices(n: int, frames: int) -> list[int]:
    """The calibration frames among a split's ``n``: ``frames`` spread evenly over every
    house (half a step off ``spread_subset``'s picks; :func:`accuracy` leaves them out when it
    evaluates the calibration split itself)."""
    step = n / max(frames, 1)
    return sorted({min(n - 1, int(step * (k + 0.5))) for k in range(min(frames, n))})


def calibration_feeds(name: str, split: str, data: str, frames: int, size: int
                      ) -> list[dict[str, np.ndarray]]:
    """``frames`` network inputs spread over a split's houses, batch 1 each."""
    from indolayout.data.dataset import IndoSceneDataset
    from indolayout.objectives import model_inputs

    ds = IndoSceneDataset(data, split, image_size=size)
    feeds = []
    for i in calibration_indices(len(ds), frames):
        item = ds[i]
        batch = {k: (v[None] if isinstance(v, torch.Tensor) else v) for k, v in item.items()}
        rgb, proj = model_inputs(name, batch, torch.device("cpu"))
        feed = {"rgb": rgb.numpy()}
        if proj is not None:
            feed["projection"] = proj.numpy()
        feeds.append(feed)
    return feeds


def networks(name: str, a: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    """(model, {variant: OrtNetwork}) of a shipped mapper."""
    from indolayout.onnx_backend import OrtNetwork, cached_onnx
    from indolayout.onnx_int8 import quantized
    from indolayout.weights import resolve_checkpoint, weights_file

    model, _ = resolve_checkpoint(name, expect=name)
    fp32 = cached_onnx(name, model, weights_file(name))
    feeds = calibration_feeds(name, a.calibration_split, a.data, a.calibration_frames,
                              int(model.config.input_size))
    paths = {"fp32": fp32, "int8 dynamic": quantized(fp32, "dynamic"),
             "int8 static": quantized(fp32, "static", feeds, calibration=a.calibration,
                                      fp32_head=a.fp32_head)}
    return model, {v: OrtNetwork(p, threads=1) for v, p in paths.items()}


def speed(nets: dict[str, Any], size: int, frames: int, rounds: int, projection: bool
          ) -> dict[str, float]:
    """Median over rounds of the mean ms per batch-1 frame, variants interleaved."""
    rng = np.random.default_rng(0)
    rgb = [rng.random((1, 3, size, size), dtype=np.float32) for _ in range(frames)]
    proj = np.zeros((1, 2, 128, 128), np.float32) if projection else None
    times: dict[str, list[float]] = {v: [] for v in nets}
    for _ in range(rounds):
        for v, net in nets.items():
            times[v].append(time_round(lambda x, net=net: net.run(x, proj), rgb))
    return {v: statistics.median(t) for v, t in times.items()}


def accuracy(name: str, model: Any, nets: dict[str, Any], a: argparse.Namespace
             ) -> dict[str, float]:
    """mIoU (%) of each variant on the evaluation frames."""
    from indolayout.data.dataset import IndoSceneDataset
    from indolayout.evaluate import evaluate_model

    ds = IndoSceneDataset(a.data, a.split, image_size=int(model.config.input_size))
    if a.split == a.calibration_split:  # choosing settings on train: leave the calibration out
        held = set(calibration_indices(len(ds), a.calibration_frames))
        ds = Subset(ds, [i for i in range(len(ds)) if i not in held])
    return {v: 100 * evaluate_model(name, model, ds, max_samples=a.max_samples, bf16=False,
                                    network=net)["metrics"]["iou_mean"] for v, net in nets.items()}


def verdict(ms: dict[str, float], miou: dict[str, float]) -> str:
    """The fastest int8 variant that is faster than fp32 and within the mIoU tolerance."""
    ok = [v for v in VARIANTS[1:] if ms[v] < ms["fp32"]
          and abs(miou[v] - miou["fp32"]) <= MIOU_TOLERANCE]
    return min(ok, key=ms.get) if ok else "none"


def markdown(rows: dict[str, dict[str, Any]], a: argparse.Namespace) -> str:
    lines = [f"# int8 under ONNX Runtime (ms per frame, batch 1, 1 thread; mIoU on {a.split}, "
             f"{a.max_samples} frames; static calibrated ({a.calibration}, {a.fp32_head} "
             f"final Conv in fp32) on {a.calibration_frames} {a.calibration_split} frames)", "",
             "| mapper | " + " | ".join(f"{v} ms | {v} mIoU" for v in VARIANTS)
             + " | passes (faster, within 0.3 mIoU) |",
             "|---|" + "---|---|" * len(VARIANTS) + "---|"]
    for name, r in rows.items():
        cells = [f"{r['ms'][v]:.1f} | {r['miou'][v]:.2f}" for v in VARIANTS]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {r['verdict']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.int8_onnx",
                                description=__doc__.split("\n")[0])
    p.add_argument("--mappers", default="indolayout,ans,occant")
    p.add_argument("--data", default="data/indoscene")
    p.add_argument("--calibration-split", default="main/select")
    p.add_argument("--calibration-frames", type=int, default=64)
    p.add_argument("--calibration", default="minmax", choices=CALIBRATIONS,
                   help="how static int8 sets activation ranges")
    p.add_argument("--fp32-head", type=int, default=0,
                   help="final Conv nodes kept in fp32 by static int8")
    p.add_argument("--split", default="main/val",
                   help="evaluation split (the calibration split itself, minus the calibration "
                        "frames, to choose settings on train)")
    p.add_argument("--max-samples", type=int, default=400)
    p.add_argument("--frames", type=int, default=30)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--out", type=Path, default=Path("results/int8"))
    a = p.parse_args(argv)
    if a.calibration_split.endswith("/val"):
        p.error("calibrate on train houses (e.g. main/select), not on a val split")
    torch.set_num_threads(1)
    rows = {}
    for name in tqdm([m.strip() for m in a.mappers.split(",") if m.strip()], desc="mappers"):
        model, nets = networks(name, a)
        from indolayout.models import get_spec

        ms = speed(nets, int(model.config.input_size), a.frames, a.rounds,
                   get_spec(name).needs_depth)
        miou = accuracy(name, model, nets, a)
        rows[name] = {"ms": ms, "miou": miou, "verdict": verdict(ms, miou)}
    md = markdown(rows, a)
    write_atomic(a.out / "int8.md", md)
    write_json(a.out / "int8.json", {"rows": rows, "provenance": provenance(vars(a))})
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
