"""Write the scan-like Habitat-layout test dataset (``pointnav_env.scan_dataset``).

    python -m experiments.make_scan_dataset --out data/scan_dataset
    python -m experiments.pointnav --mapper oracle --split val \\
        --episodes data/scan_dataset/datasets/pointnav/scans/v1/{split}/{split}.json.gz \\
        --scenes-dir data/scan_dataset/scene_datasets

Two two-storey scans per split (train, val) with holes, missing ceilings, flipped triangles
and vertex noise, exported as Y-up ``.glb`` files in Habitat's folder layout, episodes in
``content/<scene>.json.gz``. Existing scene files are reused (delete them to re-export).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    p = argparse.ArgumentParser(prog="python -m experiments.make_scan_dataset",
                                description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out", default="data/scan_dataset", help="the dataset's root folder")
    p.add_argument("--name", default="scans", help="the dataset's name in Habitat's folders")
    p.add_argument("--per-difficulty", type=int, default=4,
                   help="episodes of each difficulty per storey (fewer where a storey has none)")
    p.add_argument("--seed", type=int, default=0, help="defects and episodes")
    p.add_argument("--splits", default="train,val", help="comma-separated: train, val")
    p.add_argument("--scenes", type=int, default=2, help="scans per split")
    a = p.parse_args(argv)
    from pointnav_env.scan_dataset import write_dataset

    splits = tuple(s.strip() for s in a.splits.split(",") if s.strip())
    bad = [s for s in splits if s not in ("train", "val")]
    if bad or a.per_difficulty < 1 or a.scenes < 1:
        p.error(f"--splits takes train and/or val (got {bad}); --per-difficulty and --scenes "
                ">= 1")
    summary = write_dataset(Path(a.out), a.name, a.per_difficulty, a.seed, splits, a.scenes)
    print(json.dumps(summary, indent=1))
    root = Path(a.out)
    print(f"\nrun: python -m experiments.pointnav --mapper oracle --split val --episodes "
          f"{root}/datasets/pointnav/{a.name}/v1/{{split}}/{{split}}.json.gz --scenes-dir "
          f"{root}/scene_datasets")
    return 0


if __name__ == "__main__":
    sys.exit(main())
