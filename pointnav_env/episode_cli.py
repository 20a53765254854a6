"""The CLI that generates a split's PointNav episode file::

    python -m pointnav_env.episodes --split val --per-difficulty 10 [--num-scenes N]
        [--seed 0] [--out data/episodes/val.json.gz] [--catalog auto|none|PATH]

(run as ``python -m pointnav_env.episodes``)."""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

from pointnav_env.episode_io import save_episodes
from pointnav_env.episode_sampling import DEFAULT_RULES, generate_split_episodes
from pointnav_env.episode_types import DIFFICULTIES


# --- CLI ----------------------------------------------------------------------------------
def _parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    from pointnav_env.scene_sets import SPLITS

    p = argparse.ArgumentParser(prog="python -m pointnav_env.episodes",
                                description="Generate a PointNav episode file for a split.")
    p.add_argument("--split", required=True, choices=SPLITS)
    p.add_argument("--per-difficulty", type=int, required=True,
                   help="episodes of each difficulty (easy, medium, hard)")
    p.add_argument("--num-scenes", type=int, default=None, help="default: the split's size")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None,
                   help="output file (default data/episodes/{split}.json.gz)")
    p.add_argument("--catalog", default="auto", help="furniture catalog: auto, none or a path")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry: generate, save, print counts per difficulty and the output path."""
    from pointnav_env.scene_sets import split_scene_ids

    args = _parse_args(argv)
    out = args.out or Path("data") / "episodes" / f"{args.split}.json.gz"
    t0 = time.perf_counter()
    episodes = generate_split_episodes(args.split, args.per_difficulty, args.num_scenes,
                                       args.seed, catalog=args.catalog,
                                       progress=not args.no_progress)
    counts = {d: sum(e.difficulty == d for e in episodes) for d in DIFFICULTIES}
    meta = {"split": args.split, "per_difficulty": args.per_difficulty,
            "num_scenes": len(split_scene_ids(args.split, args.num_scenes)), "seed": args.seed,
            "catalog": str(args.catalog), "rules": asdict(DEFAULT_RULES), "counts": counts}
    save_episodes(out, episodes, metadata=meta)
    for d, n in counts.items():
        print(f"{d:>6}: {n}")
    print(f"{len(episodes)} episodes from {meta['num_scenes']} scenes in "
          f"{time.perf_counter() - t0:.1f} s -> {out}")
    return 0
