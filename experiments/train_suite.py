"""Train every model of the thesis' tables, one run after another, resumably.

    python -m experiments.train_suite --suite models     # IndoLayout, ANS, OccAnt, OccAnt RGBD
    python -m experiments.train_suite --suite ablation   # base, +boundary, +disc, +attention, all
    python -m experiments.train_suite --suite ablation --encoder efficientnet_lite0 \
        --precision fp32 --max-steps 400 --runs runs/ablation_effl0   # Table 6.2, shipped encoder
    python -m experiments.train_suite --suite ablation_seeds --encoder efficientnet_lite0 \
        --token-grid 8 --precision fp32 --epochs 3 --val-split main/select \
        --runs runs/ablation_full   # Table 6.2 at the shipped budget (scripts/ablation_full.sh)

Each run goes to ``<runs>/<run name>`` with the ``cpu`` preset (or ``--preset``) and the
options given (the same for every run of the suite, so the rows differ only in their switches);
finished runs (with ``summary.json``) are skipped and interrupted ones resume. The ablation's
"all" row is its ``indolayout`` run, the same config as the models suite's. ``ablation_seeds``
adds a second seed of the base and of the full model (7 runs); ``--attention-init`` applies to
the runs with attention only."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from indolayout.train import get_train_config, train

SUITES: dict[str, dict[str, dict]] = {
    "models": {"indolayout": {"model": "indolayout"}, "ans": {"model": "ans"},
               "occant": {"model": "occant"}, "occant_rgbd": {"model": "occant_rgbd"}},
    "ablation": {
        "ablation_base": {"attention": False, "discriminator": False, "boundary": False},
        "ablation_boundary": {"attention": False, "discriminator": False},
        "ablation_discriminator": {"attention": False, "boundary": False},
        "ablation_attention": {"discriminator": False, "boundary": False},
        "indolayout": {},
    },
}
SUITES["ablation_seeds"] = {**SUITES["ablation"],
                            "ablation_base_seed1": {**SUITES["ablation"]["ablation_base"],
                                                    "seed": 1},
                            "indolayout_seed1": {"seed": 1}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--suite", action="append", choices=list(SUITES), default=None)
    p.add_argument("--preset", default="cpu")
    p.add_argument("--data", default="data/indoscene")
    p.add_argument("--runs", default="runs")
    p.add_argument("--only", default=None, help="comma-separated run names")
    p.add_argument("--encoder", default=None, help="resnet18 | efficientnet_lite0 (every run)")
    p.add_argument("--precision", default=None, help="auto | fp32 | bf16 (every run)")
    p.add_argument("--epochs", type=int, default=None, help="every run's budget (preset's)")
    p.add_argument("--max-steps", type=int, default=None,
                   help="every run's budget in steps (the schedule ends there)")
    p.add_argument("--token-grid", type=int, default=None, help="IndoLayout tokens per side")
    p.add_argument("--val-split", default=None,
                   help="the split that picks best.pt (a held-out part of train, e.g. "
                        "main/select, keeps val for reporting)")
    p.add_argument("--attention-init", default=None, help="standard | zero (runs with attention)")
    a = p.parse_args(argv)
    common = {"encoder": a.encoder, "precision": a.precision, "epochs": a.epochs,
              "max_steps": a.max_steps, "token_grid": a.token_grid, "val_split": a.val_split}
    for suite in a.suite or ["models", "ablation"]:
        for run, over in SUITES[suite].items():
            if a.only and run not in a.only.split(","):
                continue
            out = Path(a.runs) / run
            if (out / "summary.json").exists():
                print(f"{run}: done already ({out / 'summary.json'})")
                continue
            init = a.attention_init if over.get("attention", True) else None
            cfg = get_train_config(a.preset, data_root=a.data, attention_init=init,
                                   **{"model": "indolayout", **common, **over})
            print(f"{run}: {train(cfg, out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
