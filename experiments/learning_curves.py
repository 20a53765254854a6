"""Validation mIoU against training wall-clock time for layout-model runs.

    python -m experiments.learning_curves --run runs/indolayout_effl0 [--run runs/occant ...]

Reads each run's ``log_val.csv`` (``iou_mean`` per validation; wall-clock ``seconds`` where
the run logged it, else estimated from the run's mean step time in ``last.pt``) and writes
``results/layout/learning_curves.png`` and ``.json`` (the points, with provenance), so that a
reader sees whether each curve has flattened.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

from pointnav_env.png import write_figure
from pointnav_env.provenance import provenance, write_json


def read_curve(run: str | Path) -> dict[str, Any]:
    """{"run", "steps", "minutes", "miou"} of one run folder."""
    run = Path(run)
    path = run / "log_val.csv"
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: is {run} a train_mapper run folder?")
    rows = list(csv.DictReader(path.open()))
    if not rows:
        raise ValueError(f"{path} has no validation rows yet")
    steps = [int(r["step"]) for r in rows]
    if "seconds" in rows[0]:
        seconds = [float(r["seconds"]) for r in rows]
    else:  # older runs: the mean step time of the run so far
        import torch

        state = torch.load(run / "last.pt", map_location="cpu", weights_only=True)["meta"]["state"]
        per_step = float(state["seconds"]) / max(int(state["step"]), 1)
        seconds = [s * per_step for s in steps]
    return {"run": run.name, "steps": steps, "minutes": [s / 60 for s in seconds],
            "miou": [100 * float(r["iou_mean"]) for r in rows]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.learning_curves",
                                description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--run", action="append", required=True, help="a train_mapper run folder")
    p.add_argument("--out", default="results/layout/learning_curves")
    a = p.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = [read_curve(r) for r in a.run]
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for c in curves:
        ax.plot(c["minutes"], c["miou"], marker="o", ms=3, label=c["run"])
    ax.set_xlabel("training wall-clock (min)")
    ax.set_ylabel("val mIoU (%)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_figure(fig, out.with_suffix(".png"))
    write_json(out.with_suffix(".json"), {"curves": curves, **provenance({"runs": a.run})})
    for c in curves:
        print(f"{c['run']}: {len(c['steps'])} validations, last {c['miou'][-1]:.1f} mIoU at "
              f"{c['minutes'][-1]:.1f} min")
    print(f"wrote {out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
