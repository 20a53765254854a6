"""Statistics, sample pictures and loader throughput of the IndoScene-style dataset.

``python -m experiments.dataset_stats --root data/indoscene [--split main/train]
[--out results/dataset_stats] [--bench]``

Per split folder: samples, houses, class balance of the amodal label, amodal and visible
shares (see ``indolayout.data.stats``); writes ``stats.json``, ``stats.md`` and
``samples_<name>_<subset>.png`` (rows RGB | amodal | visible) under ``--out``.

``--bench`` measures the DataLoader's samples/s at ``--bench-size`` px with 0 and 2 workers
(with and without augmentation) and writes ``bench.json``. Without a dataset under
``--root`` it benchmarks a synthetic one in a
temporary folder (``--bench-source-size`` px RGB PNGs with noise, which decode slower than
rendered images), and says so.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from indolayout.data import format as fmt
from indolayout.data.dataset import IndoSceneDataset, find_split_folders, make_loader
from indolayout.data.stats import dataset_stats, sample_grid, stats_markdown
from pointnav_env.provenance import provenance, write_atomic, write_json


@dataclass
class DatasetStatsConfig:
    root: str = "data/indoscene"
    split: str | None = None
    out: str = "results/dataset_stats"
    num_samples: int = 6
    bench: bool = False
    bench_size: int = 128
    bench_source_size: int = 128  # RGB size of the synthetic set (the generator's default)
    bench_batches: int = 12
    batch_size: int = 32
    seed: int = 0


def write_synthetic_split(folder: Path, houses: int = 2, frames: int = 64, size: int = 512,
                          seed: int = 0) -> Path:
    """A synthetic split folder in the on-disk format (for benchmarking the loader only)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) / size
    for h in range(houses):
        d = folder / fmt.house_dirname(h)
        rows = []
        for f in range(frames):
            base = np.stack([xx, yy, (xx + yy) / 2], -1) * 200 + rng.normal(0, 12, (size, size, 3))
            lab = rng.integers(0, 3, (128, 128), dtype=np.uint8)
            fmt.write_frame(d, f, {
                "rgb": np.clip(base, 0, 255).astype(np.uint8),
                "depth": 1.0 + 3.0 * yy + rng.normal(0, 0.02, (size, size)),
                "local_map": lab, "visible_map": np.where(lab == 1, 0, lab)})
            rows.append({"frame": f, "x": 0.0, "y": 0.0, "yaw": 0.0, "step": f})
        fmt.write_poses(d, rows)
        fmt.write_house_json(d, {"scene_id": f"synthetic_{h}", "seed": h,
                                 "split": "synthetic/train", "num_frames": frames})
    return folder


def _throughput(ds: IndoSceneDataset, workers: int, cfg: DatasetStatsConfig) -> float:
    """Samples/s over ``cfg.bench_batches`` batches after one warm-up batch (epochs roll
    over as needed, so a small dataset is fine)."""
    loader = make_loader(ds, min(cfg.batch_size, len(ds)), shuffle=True, workers=workers,
                         seed=cfg.seed)

    def batches() -> Iterator[dict[str, Any]]:
        while True:
            yield from loader
            ds.set_epoch(ds.epoch + 1)

    it = batches()
    next(it)  # warm-up: workers start, first files enter the page cache
    t0 = time.perf_counter()
    count = sum(next(it)["rgb"].shape[0] for _ in range(cfg.bench_batches))
    dt = time.perf_counter() - t0
    del it
    return count / dt


def run_bench(cfg: DatasetStatsConfig) -> dict[str, Any]:
    try:
        find_split_folders(cfg.root, cfg.split)
        root, source, tmp = Path(cfg.root), cfg.root, None
    except ValueError as e:
        print(f"no dataset to benchmark ({e});\nbenchmarking a synthetic "
              f"{cfg.bench_source_size} px set instead")
        tmp = tempfile.TemporaryDirectory(prefix="indoscene_bench_")
        root = write_synthetic_split(Path(tmp.name) / "synthetic" / "train",
                                     frames=cfg.batch_size * cfg.bench_batches // 2,
                                     size=cfg.bench_source_size)
        source = f"synthetic ({cfg.bench_source_size} px noisy RGB PNGs)"
    results: dict[str, Any] = {"source": source, "image_size": cfg.bench_size,
                               "batch_size": cfg.batch_size, "samples_per_s": {}}
    try:
        for augment in (False, True):
            with warnings.catch_warnings():  # augmenting a val subset is fine for timing
                warnings.simplefilter("ignore", UserWarning)
                ds = IndoSceneDataset(root, None if tmp else cfg.split,
                                      image_size=cfg.bench_size, augment=augment, seed=cfg.seed)
            for workers in (0, 2):
                key = f"workers={workers},augment={augment}"
                rate = _throughput(ds, workers, cfg)
                results["samples_per_s"][key] = rate
                print(f"loader {key:<26} {rate:8.1f} samples/s at {cfg.bench_size} px")
    finally:
        if tmp is not None:
            tmp.cleanup()
    return results


def main(argv: list[str] | None = None) -> dict[str, Any]:
    d = DatasetStatsConfig()
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--root", default=d.root)
    p.add_argument("--split", default=d.split, help='"name/subset" or "name" (default: all)')
    p.add_argument("--out", default=d.out)
    p.add_argument("--num-samples", type=int, default=d.num_samples)
    p.add_argument("--bench", action="store_true", help="also measure loader throughput")
    p.add_argument("--bench-size", type=int, default=d.bench_size)
    p.add_argument("--bench-source-size", type=int, default=d.bench_source_size,
                   help="RGB size of the synthetic set used when --root holds no dataset")
    p.add_argument("--bench-batches", type=int, default=d.bench_batches)
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--seed", type=int, default=d.seed)
    cfg = DatasetStatsConfig(**vars(p.parse_args(argv)))
    out = Path(cfg.out)
    prov = provenance(asdict(cfg))
    report: dict[str, Any] = {"provenance": prov}
    if cfg.bench:
        report["bench"] = run_bench(cfg)
        write_json(out / "bench.json", {"provenance": prov, **report["bench"]})
    try:
        folders = find_split_folders(cfg.root, cfg.split)
    except ValueError:
        if cfg.bench:  # benchmark-only run without a dataset
            return report
        raise
    stats = dataset_stats(cfg.root, cfg.split, progress=True)
    report["splits"] = stats
    for s, folder in zip(stats, folders, strict=False):
        name = str(s["split"]).replace("/", "_")
        grid = sample_grid(IndoSceneDataset(folder), out / f"samples_{name}.png",
                           num=cfg.num_samples, title=str(s["split"]))
        s["grid"] = str(grid)
        f = s["layout_fraction"]
        print(f"{s['split']:<16} houses {s['houses']:4d} samples {s['samples']:6d}  "
              f"unknown {f['unknown']:.3f} occupied {f['occupied']:.3f} free {f['free']:.3f}  "
              f"amodal share {s['amodal_share']:.3f}")
    write_json(out / "stats.json", {"provenance": prov, "splits": stats})
    write_atomic(out / "stats.md", stats_markdown(stats, prov))
    print(f"wrote {out / 'stats.json'}, {out / 'stats.md'} and {len(stats)} sample grid(s)")
    return report


if __name__ == "__main__":
    main()
