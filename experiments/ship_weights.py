"""Ship trained runs as the package's weights: evaluate each run's ``best.pt`` on the full
val split of its training source, write it with int8 weights to
``indolayout/weights/<name>.pt``, evaluate the shipped file too, and record both in
``indolayout/weights/manifest.json``.

    python -m experiments.ship_weights --runs runs --names indolayout,ans,occant,occant_rgbd
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from indolayout.checkpoints import load_checkpoint
from indolayout.data.dataset import IndoSceneDataset
from indolayout.evaluate import evaluate_model
from indolayout.objectives import target_key
from indolayout.precision import resolve_precision
from indolayout.weights import ship, shipped_path, update_entry


def train_command(cfg: dict[str, Any], out: str | Path) -> str:
    """The ``train_mapper`` command line that reproduces a run's config."""
    flags = {"attention": "--no-attention", "discriminator": "--no-discriminator",
             "boundary": "--no-boundary"}
    parts = ["python -m experiments.train_mapper", f"--model {cfg['model']}", "--preset cpu",
             f"--data {cfg['data_root']}", f"--out {out}"]
    parts += [flag for key, flag in flags.items() if cfg.get(key) is False]
    for key in ("encoder", "token_grid", "precision", "epochs"):
        if cfg.get(key) not in (None, "resnet18", "auto"):
            parts.append(f"--{key.replace('_', '-')} {cfg[key]}")
    if cfg.get("encoder_pretrained") is False:
        parts.append("--no-encoder-pretrained")
    return " ".join(parts)


def evaluate_and_ship(run: str | Path, name: str, command: str | None = None,
                      batch_size: int = 32, max_samples: int | None = None) -> dict[str, Any]:
    """Evaluate ``run/best.pt`` on its val split (all samples, or ``max_samples`` spread
    over every house) and ship it as ``name``."""
    model, blob = load_checkpoint(Path(run) / "best.pt")
    cfg = blob["meta"]["train_config"]
    ds = IndoSceneDataset(cfg["data_root"], cfg["val_split"], image_size=cfg["input_size"])
    # bf16 only where the hardware has it: emulated bf16 is ~10x slower than fp32
    kw = {"batch_size": batch_size, "max_samples": max_samples, "progress": True,
          "bf16": resolve_precision("auto") == "bf16"}
    res = evaluate_model(blob["class"], model, ds, target="layout",
                         desc=f"{name} {cfg['val_split']}", **kw)
    own = (evaluate_model(blob["class"], model, ds, target=target_key(blob["class"]),
                          desc=f"{name} own target", **kw)
           if target_key(blob["class"]) != "layout" else None)
    where = {"split": cfg["val_split"], "max_samples": max_samples}
    metrics = {**where, "amodal_target": res["metrics"],
               **({"own_target_" + target_key(blob["class"]): own["metrics"]} if own else {})}
    ship(Path(run) / "best.pt", name, command or train_command(cfg, run), metrics)
    shipped, _ = load_checkpoint(shipped_path(name))
    res_q = evaluate_model(blob["class"], shipped, ds, target="layout",
                           desc=f"{name} shipped (int8)", **kw)
    return update_entry(name, val_metrics_shipped={**where, "amodal_target": res_q["metrics"]})


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", default="runs")
    p.add_argument("--names", default="indolayout,ans,occant,occant_rgbd")
    a = p.parse_args(argv)
    for name in a.names.split(","):
        entry = evaluate_and_ship(Path(a.runs) / name, name)
        m = entry["val_metrics"]["amodal_target"]
        q = entry["val_metrics_shipped"]["amodal_target"]
        print(f"{name}: {entry['file']} {entry['megabytes']} MB, {m['samples']} val samples, "
              f"mIoU {100 * m['iou_mean']:.2f} (shipped int8: {100 * q['iou_mean']:.2f}), "
              f"F1 {100 * m['f1_mean']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
