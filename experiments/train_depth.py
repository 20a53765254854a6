"""Train the monocular depth network (the ``depth_rgb`` mapper's), self-supervised or
supervised (thesis ch. 4).

    python -m experiments.train_depth --mode self --out runs/depth_self
    python -m experiments.train_depth --mode supervised --out runs/depth_supervised
    python -m experiments.train_depth --mode self --out runs/depth_self --ship depth_rgb

Rerunning the same command resumes from ``<out>/last.pt``. ``--ship NAME`` copies the final
checkpoint into the package (int8 weights, manifest entry with the command, config, code
version and val metrics) after training.
"""

from __future__ import annotations

import os
import sys
from dataclasses import fields

from experiments.cli import add_dataclass_args, config_from_args


def main(argv: list[str] | None = None) -> int:
    import argparse

    from indolayout.depth.train import DepthTrainConfig, train_depth

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_dataclass_args(p, DepthTrainConfig())
    p.add_argument("--ship", default=None, metavar="NAME",
                   help="after training, ship last.pt as indolayout/weights/NAME.pt")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    try:
        cfg = config_from_args(DepthTrainConfig, a)
        summary = train_depth(cfg, progress=not a.no_progress)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    m = summary["val_metrics"]
    print(f"{cfg.mode}: {summary['steps']} steps in {summary['seconds'] / 60:.1f} min; val "
          f"a1 {m['raw']['a1']:.3f} abs_rel {m['raw']['abs_rel']:.3f} rmse {m['raw']['rmse']:.3f}"
          f" (median-scaled a1 {m['median_scaled']['a1']:.3f})")
    if a.ship:
        from indolayout.weights import ship

        command = "python -m experiments.train_depth " + " ".join(
            f"--{f.name.replace('_', '-')} {getattr(cfg, f.name)}" for f in fields(cfg)
            if getattr(cfg, f.name) != f.default)
        ship(os.path.join(cfg.out, "last.pt"), a.ship, command, {
            "split": cfg.val_split, "max_samples": cfg.val_frames, "depth": m})
        print(f"shipped as {a.ship}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
