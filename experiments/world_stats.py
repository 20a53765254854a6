"""What changed between the house generator versions: statistics of v1 and v2 houses side by
side, with a top-down plan and a strip of egocentric frames per world.

    python -m experiments.world_stats [--split train] [--houses 12] [--per-difficulty 2]
    python -m experiments.bench_world --worlds ...     (the same)

Per house (the first ``--houses`` of the split, the same seeds in both worlds): floor area
(m^2, the rooms' interiors), rooms, the share of the floor occupied in the body band
(0.2-1.5 m, what the agent bumps into), obstacles per 10 m^2 of floor (furniture, clutter,
door leaves and cut corners: the scene objects that stand on the floor). Per episode
(``--per-difficulty`` of each difficulty, Habitat's rules): the narrowest passage on the
shortest path (twice the smallest clearance to an obstacle or wall along it, its first and
last 0.3 m left out) and the geodesic / Euclidean ratio. Writes ``stats.json`` (config,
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

from pointnav_env.provenance import provenance, write_atomic, write_json

FLOOR_STANDING = ("wall", "floor", "ceiling", "door_frame", "window", "rug")
END_MARGIN = 0.3  # m of the path left out at each end for the narrowest passage


@dataclass
class WorldStatsConfig:
    worlds: tuple[str, ...] = ("v1", "v2")
    split: str = "train"
    houses: int = 12
    per_difficulty: int = 2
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


def narrowest_passage(path: np.ndarray, clearance: np.ndarray, grid) -> float:
    """Twice the smallest clearance (m) at points every 2.5 cm along ``path`` (K, 2), its
    first and last :data:`END_MARGIN` metres left out (``nan`` for a shorter path)."""
    seg = np.diff(path, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    total = float(lengths.sum())
    if total <= 2 * END_MARGIN:
        return float("nan")
    s = np.arange(END_MARGIN, total - END_MARGIN, grid.resolution)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    t = ((s - cum[k]) / np.maximum(lengths[k], 1e-9))[:, None]
    pts = path[k] + t * seg[k]
    rc = grid.world_to_cell(pts)
    ok = grid.contains(rc)
    return 2.0 * float(clearance[rc[ok, 0], rc[ok, 1]].min()) if ok.any() else float("nan")


def episode_stats(bundle, episode, clearance, grid) -> dict[str, float]:
    a, b = np.asarray(episode.start_position[:2]), np.asarray(episode.goal_position[:2])
    path = bundle.navmap.shortest_path(a, b)
    geo = bundle.navmap.geodesic_distance(a, b)
    return {"difficulty": episode.difficulty, "geodesic_m": float(geo),
            "geodesic_ratio": float(geo / max(np.linalg.norm(b - a), 1e-6)),
            "narrowest_passage_m": narrowest_passage(path, clearance, grid)}


def _world_rows(world: str, cfg: WorldStatsConfig) -> tuple[list[dict], list[dict], list]:
    from pointnav_env.episode_sampling import generate_split_episodes  # noqa: PLC0415
    from pointnav_env.scene_sets import BundleCache, split_scene_ids  # noqa: PLC0415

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
    return houses, episodes, [cache.get(ids[0])]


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
        "passage_under_0.6m_share": float((passage < 0.6).mean()) if passage.size else float("nan"),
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
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from pointnav_env.render import Renderer  # noqa: PLC0415

    fig, axes = plt.subplots(len(bundles), cfg.frames + 1,
                             figsize=(2.6 * (cfg.frames + 1), 2.8 * len(bundles)), squeeze=False)
    for row, (world, bundle) in zip(axes, bundles.items()):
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
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run(cfg: WorldStatsConfig) -> dict:
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, summary, firsts = {}, {}, {}
    for world in cfg.worlds:
        houses, episodes, (first,) = _world_rows(world, cfg)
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
    p.add_argument("--per-difficulty", type=int, default=2, help="episodes per difficulty")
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
