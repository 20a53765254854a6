"""What changed between the house generator versions: statistics of v1 and v2 houses side by
side, with a top-down plan and a strip of egocentric frames per world.

    python -m experiments.world_stats [--split train] [--houses 12] [--per-difficulty 12]
    python -m experiments.bench_world --worlds ...     (the same)

Per house (the first ``--houses`` of the split, the same seeds in both worlds): floor area
(m^2, the rooms' interiors), rooms, the share of the floor occupied in the body band
(0.2-1.5 m, what the agent bumps into), obstacles per 10 m^2 of floor (furniture, clutter,
door leaves and cut corners: the scene objects that stand on the floor). Per episode
(``--per-difficulty`` of each difficulty over the split, Habitat's rules): the narrowest
passage between start and goal (the bottleneck of the widest route: twice the largest
clearance to obstacles and walls that still joins them; the shortest path itself grazes
every corner at the agent's radius) and the geodesic / Euclidean ratio. Writes ``stats.json``
(config,
code version, machine, per-house and per-episode rows), ``stats.md`` and ``worlds.png``
under ``--out``.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from pointnav_env.png import write_figure
from pointnav_env.provenance import provenance, write_atomic, write_json

FLOOR_STANDING = ("wall", "floor", "ceiling", "door_frame", "window", "rug")
END_MARGIN = 0.3  # m of the path left out at each end for the narrowest passage


@dataclass
class WorldStatsConfig:
    worlds: tuple[str, ...] = ("v1", "v2")
    split: str = "train"
    houses: int = 12
    per_difficulty: int = 12
    seed: int = 0
    catalog: str = "auto"
    frames: int = 5
    out: str = "results/world_stats"


def house_stats(bundle) -> dict[str, float]:
    """Floor, rooms, occupied share and obstacle density of one house's bundle."""
    scene, fine = bundle.scene, bundle.fine
    floor_m2 = float(sum(r.area for r in scene.rooms))
    standing = sum(1 for o in scene.objects if o.category not in FLOOR_STANDING
                   or o.name.endswith("/cut_corner"))
    return {"floor_m2": floor_m2, "rooms": len(scene.rooms),
            "occupied_share": float((fine.floor & fine.obstacle).sum() / max(fine.floor.sum(), 1)),
            "obstacles_per_10m2": 10.0 * standing / floor_m2}


def clearance_field(bundle) -> tuple[np.ndarray, object]:
    """(rows, cols) metres from each free cell of the fine map to the nearest obstacle,
    wall or edge of the floor, and the grid it lives on."""
    free = bundle.fine.free.astype(np.uint8)
    dist = cv2.distanceTransform(np.pad(free, 1), cv2.DIST_L2, 5)[1:-1, 1:-1]
    return dist * bundle.fine.grid.resolution, bundle.fine.grid


def narrowest_passage(a: np.ndarray, b: np.ndarray, clearance: np.ndarray, grid,
                      iterations: int = 14) -> float:
    """The narrowest gap (m) an agent must pass between world points ``a`` and ``b`` (2,):
    twice the largest clearance ``r`` for which the cells of clearance >= ``r`` still join
    them (the bottleneck of the widest route; the floor within :data:`END_MARGIN` of either
    end counts as open). ``nan`` when they are not joined at all. (The shortest path
    itself grazes every corner at the agent's radius, so clearance along it says little.)"""
    ends = np.zeros(clearance.shape, bool)
    rows, cols = np.indices(clearance.shape)
    for p in (a, b):
        r, c = grid.world_to_cell(np.asarray(p, float)[None])[0]
        ends |= (rows - r) ** 2 + (cols - c) ** 2 <= (END_MARGIN / grid.resolution) ** 2
    ends &= clearance > 0
    ra, ca = grid.world_to_cell(np.asarray(a, float)[None])[0]
    rb, cb = grid.world_to_cell(np.asarray(b, float)[None])[0]

    def joined(r: float) -> bool:
        mask = ((clearance >= r) | ends).astype(np.uint8)
        _, labels = cv2.connectedComponents(mask, connectivity=8)
        return labels[ra, ca] != 0 and labels[ra, ca] == labels[rb, cb]

    if not joined(1e-9):
        return float("nan")
    lo, hi = 0.0, float(clearance.max())
    for _ in range(iterations):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if joined(mid) else (lo, mid)
    return 2.0 * lo


def episode_stats(bundle, episode, clearance, grid) -> dict[str, float]:
    a, b = np.asarray(episode.start_position[:2]), np.asarray(episode.goal_position[:2])
    geo = bundle.navmap.geodesic_distance(a, b)
    return {"difficulty": episode.difficulty, "geodesic_m": float(geo),
            "geodesic_ratio": float(geo / max(np.linalg.norm(b - a), 1e-6)),
            "narrowest_passage_m": narrowest_passage(a, b, clearance, grid)}


def _world_rows(world: str, cfg: WorldStatsConfig) -> tuple[list[dict], list[dict], object]:
    from pointnav_env.episode_sampling import generate_split_episodes
    from pointnav_env.scene_sets import BundleCache, split_scene_ids

    cache = BundleCache(capacity=cfg.houses + 1, catalog=cfg.catalog)
    ids = split_scene_ids(cfg.split, cfg.houses, world)
    houses = []
    for sid in tqdm(ids, desc=f"{world} houses", dynamic_ncols=True):
        houses.append({"scene_id": sid, **house_stats(cache.get(sid))})
    eps = generate_split_episodes(cfg.split, cfg.per_difficulty, num_scenes=cfg.houses,
                                  seed=cfg.seed, catalog=cfg.catalog, progress=False,
                                  navmap_fn=lambda sid: cache.get(sid).navmap, world=world)
    episodes, fields = [], {}
    for e in eps:
        if e.scene_id not in fields:
            fields[e.scene_id] = clearance_field(cache.get(e.scene_id))
        episodes.append({"scene_id": e.scene_id, "episode_id": e.episode_id,
                         **episode_stats(cache.get(e.scene_id), e, *fields[e.scene_id])})
    return houses, episodes, cache.get(ids[0])  # the first house's bundle, for the picture


def summarise(houses: list[dict], episodes: list[dict]) -> dict[str, float]:
    """Means over houses and medians / shares over episodes."""
    passage = np.array([e["narrowest_passage_m"] for e in episodes], float)
    passage = passage[np.isfinite(passage)]
    return {
        "houses": len(houses), "episodes": len(episodes),
        "floor_m2": float(np.mean([h["floor_m2"] for h in houses])),
        "rooms": float(np.mean([h["rooms"] for h in houses])),
        "occupied_share": float(np.mean([h["occupied_share"] for h in houses])),
        "obstacles_per_10m2": float(np.mean([h["obstacles_per_10m2"] for h in houses])),
        "narrowest_passage_median_m": float(np.median(passage)) if passage.size else float("nan"),
        "passage_under_0.7m_share": float((passage < 0.7).mean()) if passage.size else float("nan"),
        "geodesic_ratio_median": float(np.median([e["geodesic_ratio"] for e in episodes])),
    }


def markdown(summary: dict[str, dict], cfg: WorldStatsConfig) -> str:
    keys = list(next(iter(summary.values())))
    head = "| | " + " | ".join(summary) + " |\n|---|" + "---|" * len(summary) + "\n"
    rows = "".join(f"| {k} | " + " | ".join(f"{summary[w][k]:.3g}" for w in summary) + " |\n"
                   for k in keys)
    return (f"# Worlds side by side ({cfg.split} split, first {cfg.houses} houses, "
            f"{cfg.per_difficulty} episodes per difficulty)\n\n" + head + rows)


def picture(bundles: dict[str, object], cfg: WorldStatsConfig, path: Path) -> None:
    """Per world: the first house's top-down layout and ``cfg.frames`` egocentric frames."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pointnav_env.render import Renderer

    fig, axes = plt.subplots(len(bundles), cfg.frames + 1,
                             figsize=(2.6 * (cfg.frames + 1), 2.8 * len(bundles)), squeeze=False)
    for row, (world, bundle) in zip(axes, bundles.items(), strict=False):
        row[0].imshow(bundle.fine_classes, cmap="gray", interpolation="nearest")
        row[0].set_title(f"{world}: {bundle.scene_id}", fontsize=8)
        rng = np.random.default_rng(cfg.seed)
        r = Renderer(192, 192, scene=bundle.scene)
        for ax in row[1:]:
            x, y = bundle.navmap.sample_navigable_point(rng)
            rgb, _ = r.render(x, y, float(rng.uniform(-np.pi, np.pi)))
            ax.imshow(rgb)
        for ax in row:
            ax.set_axis_off()
    fig.tight_layout()
    write_figure(fig, path, dpi=90)
    plt.close(fig)


def run(cfg: WorldStatsConfig) -> dict:
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, summary, firsts = {}, {}, {}
    for world in cfg.worlds:
        houses, episodes, first = _world_rows(world, cfg)
        rows[world] = {"houses": houses, "episodes": episodes}
        summary[world] = summarise(houses, episodes)
        firsts[world] = first
    picture(firsts, cfg, out / "worlds.png")
    md = markdown(summary, cfg)
    write_atomic(out / "stats.md", md)
    result = {"summary": summary, "rows": rows, "provenance": provenance(asdict(cfg))}
    write_json(out / "stats.json", result)
    print(md)
    return result


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    p = argparse.ArgumentParser(prog="python -m experiments.world_stats",
                                description=__doc__.split("\n")[0])
    p.add_argument("--split", default="train", help="train | val | test")
    p.add_argument("--houses", type=int, default=12)
    p.add_argument("--per-difficulty", type=int, default=12,
                   help="episodes per difficulty over the split")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--catalog", default="auto", help="Sweet Home 3D furniture: auto | none | DIR")
    p.add_argument("--frames", type=int, default=5, help="egocentric frames per world")
    p.add_argument("--out", default="results/world_stats")
    a = p.parse_args(argv)
    if a.houses < 1 or a.per_difficulty < 1:
        p.error("--houses and --per-difficulty must be at least 1")
    run(WorldStatsConfig(split=a.split, houses=a.houses, per_difficulty=a.per_difficulty,
                         seed=a.seed, catalog=a.catalog, frames=a.frames, out=a.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
