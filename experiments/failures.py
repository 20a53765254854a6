"""Fig. 6.4 / section 6.7: how the layout models fail. Counts each kind of error
(:mod:`indolayout.failures`: merged objects across a passage, hallucinated objects, missed thin
obstacles, missed walls) in every frame, for every model, over the same frames, and draws the
first model's worst frames by occupied IoU.

    python -m experiments.failures [--models indolayout,ans,occant] [--split main/val]
        [--checkpoint NAME=PATH ...] [--max-samples 400] [--worst 0.1] [--out results/failures]

Per model: the share of frames with each kind (and the mean count per frame), on all frames
and on the model's worst ``--worst`` share of frames by occupied IoU. Writes
``failures.json`` (per model, each kind's count and the occupied IoU of every frame, in the
order of ``frames``; config, code version, machine), ``failures.md`` and
``failures.png`` under ``--out``.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from experiments.cli import add_model_args, models_from_args
from pointnav_env.provenance import provenance, write_atomic, write_json


@dataclass
class FailuresConfig:
    models: tuple[str, ...] = ("indolayout", "ans", "occant")
    checkpoints: dict[str, str] = field(default_factory=dict)  # name -> path; else shipped
    data: str = "data/indoscene"
    split: str = "main/val"
    max_samples: int = 400
    worst: float = 0.1
    batch_size: int = 32
    figure_frames: int = 6
    out: str = "results/failures"


def predictions(name: str, model: torch.nn.Module, ds, idx: list[int], batch: int
                ) -> np.ndarray:
    """(len(idx), 128, 128) fp32 class predictions of the frames ``idx``."""
    from indolayout.inference import predict

    out = []
    for i in tqdm(range(0, len(idx), batch), desc=name, dynamic_ncols=True, leave=False):
        rgb = torch.stack([ds[j]["rgb"] for j in idx[i:i + batch]])
        out.append(predict(name, model, rgb, precision="fp32")[1].numpy())
    return np.concatenate(out)


def kind_rates(errors: list[Any], frames: np.ndarray) -> dict[str, dict[str, float]]:
    """{kind: {share of the frames with it, mean count per frame}} over ``frames``."""
    from indolayout.failures import KINDS

    counts = np.array([[getattr(errors[i], k) for k in KINDS] for i in frames], float)
    return {k: {"share": float((counts[:, j] > 0).mean()), "mean": float(counts[:, j].mean())}
            for j, k in enumerate(KINDS)}


def run(cfg: FailuresConfig) -> dict[str, Any]:
    from indolayout.data.dataset import IndoSceneDataset
    from indolayout.evaluate import spread_subset
    from indolayout.failures import KINDS, frame_errors
    from indolayout.weights import resolve_checkpoint

    torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
    ds = IndoSceneDataset(cfg.data, cfg.split, with_visible=False)
    idx = spread_subset(len(ds), cfg.max_samples)
    truth = np.stack([ds.labels(i)[0] for i in idx]).astype(np.int64)
    rows, per_frame, first = {}, {}, None
    for name in cfg.models:
        model, _ = resolve_checkpoint(cfg.checkpoints.get(name, name), expect=name)
        pred = predictions(name, model, ds, idx, cfg.batch_size)
        errors = [frame_errors(p, t) for p, t in zip(pred, truth, strict=True)]
        iou = np.array([e.iou_occupied for e in errors])
        worst = np.argsort(iou, kind="stable")[:max(1, int(round(cfg.worst * len(idx))))]
        rows[name] = {"all": kind_rates(errors, np.arange(len(idx))),
                      "worst": kind_rates(errors, worst),
                      "worst_iou_max": float(iou[worst].max())}
        per_frame[name] = {k: [getattr(e, k) for e in errors] for k in KINDS}
        per_frame[name]["iou_occupied"] = [round(e.iou_occupied, 5) for e in errors]
        first = first or (name, pred, errors, worst)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(rows, cfg, len(idx))
    write_atomic(out / "failures.md", md)
    from experiments.failures_figure import draw

    name, pred, errors, worst = first
    draw(ds, idx, truth, pred, errors, worst[:cfg.figure_frames], name, out / "failures.png")
    frames = [{"house": ds.locate(i)[0].name, "row": ds.locate(i)[1]} for i in idx]
    write_json(out / "failures.json", {"rows": rows, "per_frame": per_frame, "frames": frames,
                                       "provenance": provenance(asdict(cfg))})
    print(md)
    return rows


def markdown(rows: dict[str, Any], cfg: FailuresConfig, n: int) -> str:
    from indolayout.failures import KINDS

    lines = [f"# How the layout models fail ({cfg.split}, {n} frames)", "",
             "Share of frames with each kind of error (mean count per frame), over all frames "
             f"and over each model's worst {cfg.worst:.0%} by occupied IoU.", "",
             "| model | frames | " + " | ".join(KINDS) + " |",
             "|---|---|" + "---|" * len(KINDS)]
    for name, r in rows.items():
        for which in ("all", "worst"):
            cells = [f"{r[which][k]['share']:.2f} ({r[which][k]['mean']:.2f})" for k in KINDS]
            label = "all" if which == "all" else f"worst (IoU <= {r['worst_iou_max']:.2f})"
            lines.append(f"| {name} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def parse(argv: list[str] | None) -> FailuresConfig:
    d = FailuresConfig()
    p = argparse.ArgumentParser(prog="python -m experiments.failures",
                                description=__doc__.split("\n")[0])
    add_model_args(p, d.models)
    p.add_argument("--data", default=d.data)
    p.add_argument("--split", default=d.split)
    p.add_argument("--max-samples", type=int, default=d.max_samples)
    p.add_argument("--worst", type=float, default=d.worst)
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--figure-frames", type=int, default=d.figure_frames)
    p.add_argument("--out", default=d.out)
    a = p.parse_args(argv)
    if not 0 < a.worst <= 1:
        p.error(f"--worst is a share of frames in (0, 1], got {a.worst}")
    models, checkpoints = models_from_args(p, a)
    return FailuresConfig(models=models, checkpoints=checkpoints,
                          data=a.data, split=a.split, max_samples=a.max_samples,
                          worst=a.worst, batch_size=a.batch_size,
                          figure_frames=a.figure_frames, out=a.out)


def main(argv: list[str] | None = None) -> int:
    run(parse(argv))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
