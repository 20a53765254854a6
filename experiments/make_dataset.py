"""Generate the IndoScene-style layout dataset.

    python -m experiments.make_dataset --preset cpu --out data/indoscene \\
        [--splits main/train,main/val] [--workers 2 | --ray [ADDRESS]] [--shard i/N] \\
        [--houses-per-split 10 | main/train=10,main/val=2] [--frames-per-house 250] [--seed 0]

Resumable (finished houses are skipped); shards are merged by one more run without --shard.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

from experiments.cli import add_parallel_args
from experiments.ray_dataset import HousesFailedError
from indolayout.data.generate import generate_dataset, get_preset


def _houses(text: str, keys: list[str]) -> dict[str, int]:
    if "=" not in text:
        return dict.fromkeys(keys, int(text))
    out = {}
    for part in text.split(","):
        k, v = part.split("=")
        out[k.strip()] = int(v)
    return out


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--preset", default="cpu", help="cpu | paper | tiny")
    p.add_argument("--out", default="data/indoscene")
    p.add_argument("--splits", default=None, help="comma-separated split keys (default: all)")
    add_parallel_args(p, "houses")
    p.add_argument("--shard", default="0/1", help="i/N: only houses with index %% N == i")
    p.add_argument("--houses-per-split", default=None,
                   help="N for every chosen split, or key=N,key=N")
    p.add_argument("--frames-per-house", type=int, default=None)
    p.add_argument("--image-size", type=int, default=None)
    p.add_argument("--catalog", default=None, help="auto | none | a catalog folder")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--bench-json", default=None,
                   help="also write the samples/s of this run here "
                        "(e.g. results/bench_dataset.json)")
    a = p.parse_args(argv)
    cfg = get_preset(a.preset)
    keys = a.splits.split(",") if a.splits else list(cfg.houses_per_split)
    over = {}
    if a.houses_per_split is not None:
        over["houses_per_split"] = {**cfg.houses_per_split, **_houses(a.houses_per_split, keys)}
    for name in ("frames_per_house", "image_size", "catalog", "seed"):
        if getattr(a, name) is not None:
            over[name] = getattr(a, name)
    cfg = dataclasses.replace(cfg, **over)
    i, n = (int(x) for x in a.shard.split("/"))
    t0 = time.perf_counter()
    try:
        runner = None
        if a.ray:
            from experiments.ray_dataset import ray_house_runner
            from experiments.ray_pool import connect, ray_actors

            connect(a.ray)
            runner = ray_house_runner(a.ray, ray_actors(a.workers))
        manifests = generate_dataset(cfg, a.out, keys, workers=a.workers, shard=(i, n),
                                     progress=not a.no_progress, runner=runner)
    except (ValueError, ImportError, ConnectionError, HousesFailedError) as e:
        # config mismatch, zero samples, bad split, no Ray, failed houses: a clear message
        print(f"error: {e}", file=sys.stderr)
        return 2
    dt = time.perf_counter() - t0
    for key, man in manifests.items():
        t = man["totals"]
        print(f"{key:12s} houses {t['houses']:4d} frames {t['frames']:6d} filter {t['filter']}")
    frames = sum(m["totals"]["frames"] for m in manifests.values())
    print(f"done in {dt:.1f} s: {frames} samples in the output, {frames / dt:.2f} samples/s "
          f"with {a.workers} worker(s) (only meaningful for a fresh --out)")
    if a.bench_json:
        from pointnav_env.provenance import provenance, write_json

        write_json(a.bench_json, {"samples": frames, "seconds": round(dt, 2),
                                  "samples_per_s": round(frames / dt, 3), "workers": a.workers,
                                  "out": a.out, "provenance": provenance(
                                      dataclasses.asdict(cfg))})
    return 0


if __name__ == "__main__":
    sys.exit(main())
