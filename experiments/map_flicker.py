"""How steady each mapper's registered map is next to the agent (issue 30: why OccAnt RGB's
agent loses to ANS RGB's although its maps score higher).

    python -m experiments.map_flicker [--split train] [--episodes 24] [--radius 1.0]
        [--mapper occant --mapper ans --mapper indolayout] [--backend onnxruntime]
        [--out results/map_flicker]

Every mapper sees the same frames: the shortest-path follower walks each episode, and at each
step every mapper predicts a local map that is registered into its own global map exactly as
the navigator registers it (:func:`agents.global_map.register`, the navigator's map config);
the oracle mapper's map is the reference. Inside a disk of ``--radius`` m around the agent,
:mod:`agents.map_stability` counts per step the obstacle cells that flipped since the last
step, the reference obstacles the map calls free and the reference free cells it calls
obstacle. Writes ``flicker.json`` (config, code version, per mapper and per episode) and
``flicker.md``, and ``flicker.png`` (the per-step flip share along one episode per mapper).
Train houses by default: nothing here is tuned, but a fix chosen from it must be chosen there.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

import pointnav_env  # noqa: F401  (registers the envs)
from agents.global_map import new_global_map, probs_to_channels, register
from agents.map_stability import NearField, near_field, summarise
from agents.mappers import make_mapper
from agents.navigator_config import NavigatorConfig
from pointnav_env.follower import ShortestPathFollower
from pointnav_env.measures import STOP
from pointnav_env.png import write_figure
from pointnav_env.provenance import provenance, write_atomic, write_json

SENSORS = ("rgb", "depth", "local_map", "pose", "pointgoal_with_gps_compass")


@dataclass
class FlickerConfig:
    split: str = "train"
    num_scenes: int = 8
    episodes: int = 24
    max_steps: int = 200
    radius: float = 1.0
    mappers: list[str] = field(default_factory=lambda: ["occant", "ans", "indolayout"])
    backend: str = "onnxruntime"
    seed: int = 0
    out: str = "results/map_flicker"


def _episode(env, names: list[str], mappers: dict[str, Any], cfg: FlickerConfig,
             seed: int | None) -> dict[str, list[NearField]]:
    """One follower episode: every mapper's near-field counts per step."""
    mcfg = NavigatorConfig().map
    obs, _ = env.reset(seed=seed)
    follower = ShortestPathFollower(env)
    maps = {n: new_global_map(mcfg) for n in ["oracle", *names]}
    prev: dict[str, np.ndarray | None] = dict.fromkeys(names)
    steps: dict[str, list[NearField]] = {n: [] for n in names}
    for _ in range(cfg.max_steps):
        pose = tuple(float(v) for v in obs["pose"])
        for n in maps:
            probs = mappers[n].predict(obs)
            register(maps[n], probs_to_channels(probs), pose, mcfg, inplace=True)
        for n in names:
            counts, prev[n] = near_field(maps[n], prev[n], maps["oracle"], mcfg, pose[:2],
                                         cfg.radius)
            steps[n].append(counts)
        action = follower.act()
        if action == STOP:
            break
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            break
    return steps


def run(cfg: FlickerConfig) -> dict[str, Any]:
    torch.set_num_threads(1)
    env = gym.make("IndoPointNav-v0", split=cfg.split, num_scenes=cfg.num_scenes,
                   sensors=SENSORS, balanced=True)
    mappers = {"oracle": make_mapper("oracle")}
    for n in cfg.mappers:
        mappers[n] = make_mapper(n, backend=cfg.backend)
    per_episode: list[dict[str, Any]] = []
    pooled: dict[str, list[NearField]] = {n: [] for n in cfg.mappers}
    traces: dict[str, list[float]] = {}
    for k in tqdm(range(cfg.episodes), desc="episodes", dynamic_ncols=True):
        steps = _episode(env, cfg.mappers, mappers, cfg, cfg.seed if k == 0 else None)
        ep = env.unwrapped.episode
        per_episode.append({"episode_id": ep.episode_id, "scene_id": ep.scene_id,
                            "difficulty": ep.difficulty,
                            **{n: summarise(s) for n, s in steps.items()}})
        for n, s in steps.items():
            pooled[n].extend(s)
            if k == 0:
                traces[n] = [c.flips / max(c.cells, 1) for c in s]
    env.close()
    rows = {n: summarise(s) for n, s in pooled.items()}
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    md = _markdown(rows, cfg)
    write_atomic(out / "flicker.md", md)
    _figure(traces, out / "flicker.png")
    write_json(out / "flicker.json", {"rows": rows, "episodes": per_episode,
                                      "provenance": provenance(asdict(cfg))})
    print(md)
    return rows


def _markdown(rows: dict[str, dict[str, float]], cfg: FlickerConfig) -> str:
    lines = [f"# Near-field map stability ({cfg.split}, {cfg.episodes} follower episodes, "
             f"{cfg.radius:g} m disk)", "",
             "| mapper | steps | obstacle cells flipped per step | steps with a flip | "
             "reference obstacles called free | reference free called obstacle |",
             "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for n, r in rows.items():
        lines.append(f"| {n} | {r['steps']} | {100 * r['flip_rate']:.2f} % | "
                     f"{100 * r['steps_with_flips']:.1f} % | {100 * r['false_free_rate']:.1f} % "
                     f"| {100 * r['false_obstacle_rate']:.1f} % |")
    lines += ["", "Shares of the disk's cells (flips), of the reference's obstacle cells "
              "(called free) and of its explored free cells (called obstacle), pooled over "
              "steps. Reference: the oracle mapper's map, registered the same way.", ""]
    return "\n".join(lines)


def _figure(traces: dict[str, list[float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 2.6))
    for n, t in traces.items():
        ax.plot(100 * np.asarray(t), label=n, lw=1)
    ax.set_xlabel("step (first episode)")
    ax.set_ylabel("obstacle cells flipped (% of disk)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    write_figure(fig, path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    d = FlickerConfig()
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--split", default=d.split)
    p.add_argument("--num-scenes", type=int, default=d.num_scenes)
    p.add_argument("--episodes", type=int, default=d.episodes)
    p.add_argument("--max-steps", type=int, default=d.max_steps)
    p.add_argument("--radius", type=float, default=d.radius, help="near-field disk, m")
    p.add_argument("--mapper", action="append", default=None)
    p.add_argument("--backend", default=d.backend, choices=("torch", "onnxruntime", "auto"))
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--out", default=d.out)
    a = p.parse_args(argv)
    if a.episodes < 1:
        p.error("--episodes must be at least 1")
    cfg = FlickerConfig(a.split, a.num_scenes, a.episodes, a.max_steps, a.radius,
                        a.mapper or d.mappers, a.backend, a.seed, a.out)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    run(cfg)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
