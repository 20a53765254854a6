"""Fit a mapper's temperature on train-side frames, report what it does to calibration on
other splits, and (``--ship``) record it with the shipped weights so agents use it:

    python -m experiments.calibrate --weights indolayout_v2 --fit-split main_v2/select \\
        --report-splits main_v2/val,heldout_v2/val --ship

Writes ``<out>/<weights>.json`` (temperature, NLL and ECE before / after per split, config,
code version). See :mod:`indolayout.temperature`.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from indolayout.data.dataset import IndoSceneDataset
from indolayout.temperature import collect_logits, ece_at, fit_temperature, nll
from indolayout.weights import resolve_checkpoint, update_entry
from pointnav_env.provenance import provenance, write_json


def _split_report(name: str, model, data: str, split: str, size: int, temperature: float,
                  frames: int) -> dict:
    logits, labels = collect_logits(name, model, IndoSceneDataset(data, split, image_size=size),
                                    max_frames=frames)
    before, after = ece_at(name, logits, labels, 1.0), ece_at(name, logits, labels, temperature)
    return {"nll_before": nll(name, logits, labels, 1.0),
            "nll_after": nll(name, logits, labels, temperature),
            "ece_before": before, "ece_after": after, "cells": len(labels)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--weights", required=True, help="shipped name (indolayout_v2) or a .pt path")
    p.add_argument("--data", default="data/indoscene")
    p.add_argument("--fit-split", default="main_v2/select", help="train-side frames to fit on")
    p.add_argument("--report-splits", default="", help="comma-separated splits to report on")
    p.add_argument("--frames", type=int, default=256, help="frames per split (spread evenly)")
    p.add_argument("--ship", action="store_true", help="record the temperature in the manifest")
    p.add_argument("--out", default="results/calibration")
    a = p.parse_args(argv)
    try:
        model, blob = resolve_checkpoint(a.weights)
        name, size = blob["class"], int(model.config.input_size)
        logits, labels = collect_logits(name, model, IndoSceneDataset(
            a.data, a.fit_split, image_size=size), max_frames=a.frames)
        fit = fit_temperature(name, logits, labels)
        splits = [s for s in a.report_splits.split(",") if s]
        report = {s: _split_report(name, model, a.data, s, size, fit.temperature, a.frames)
                  for s in splits}
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{a.weights}: T = {fit.temperature:.3f} on {a.fit_split} "
          f"(NLL {fit.nll_before:.4f} -> {fit.nll_after:.4f})")
    for s, r in report.items():
        print(f"  {s:16s} ECE mean {r['ece_before']['ece_mean']:.4f} -> "
              f"{r['ece_after']['ece_mean']:.4f}   NLL {r['nll_before']:.4f} -> "
              f"{r['nll_after']:.4f}")
    record = {"weights": a.weights, "model": name, "fit_split": a.fit_split,
              "fit": dataclasses.asdict(fit), "splits": report,
              "provenance": provenance(vars(a))}
    write_json(Path(a.out) / f"{Path(a.weights).stem}.json", record)
    if a.ship:
        update_entry(a.weights, temperature={"value": fit.temperature, "fit_split": a.fit_split,
                                             "command": " ".join(sys.argv)})
    return 0


if __name__ == "__main__":
    sys.exit(main())
