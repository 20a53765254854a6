"""Benchmark of the render-free envs, IndoWaypoint-v0 and IndoMapNav-v0: env steps per
second on one core.

``python -m experiments.bench_waypoint [--steps 50000] [--mapnav-steps 5000]
[--out results/bench_waypoint.json]``

Measures one env in this process (one core: torch is not involved) with random actions,
resets counted in the time, with actuation noise off and on; then the same loop with the
shipped PPO local policy choosing the actions (env + policy inference, batch of one), when
that policy exists. IndoWaypoint-v0's target is 2,000+ env steps/s per core. Then
IndoMapNav-v0 (agents.mapnav_env: the registered map, both crops) with random motions
(forward-biased, no STOP), noise off and on (actuation and odometry), with every house kept
in memory (``scene_cache``: a training run keeps its houses too; otherwise a house is built
again, ~0.5 s, whenever the episodes cycle past the default 4; they are built before the
clock starts); its target is 3,000. Resets (episode sampling, ~14 ms) are counted in the time.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from tqdm import tqdm

from experiments.cli import add_dataclass_args, config_from_args
from pointnav_env.provenance import provenance, write_json


@dataclass
class WaypointBenchConfig:
    steps: int = 50_000
    policy_steps: int = 5_000
    mapnav_steps: int = 5_000
    split: str = "val"
    num_scenes: int = 5
    seed: int = 0
    out: str = "results/bench_waypoint.json"


def _loop(env, steps: int, choose: Callable[[dict], int], desc: str) -> dict[str, float]:
    obs, _ = env.reset(seed=0)
    episodes, resetting = 0, 0.0
    t0 = time.perf_counter()
    for _ in tqdm(range(steps), desc=desc, leave=False, mininterval=1.0):
        obs, _, term, trunc, _ = env.step(choose(obs))
        if term or trunc:
            t1 = time.perf_counter()
            obs, _ = env.reset()
            resetting += time.perf_counter() - t1
            episodes += 1
    wall = time.perf_counter() - t0
    return {"steps": steps, "episodes": episodes, "seconds": round(wall, 2),
            "reset_seconds": round(resetting, 2), "steps_per_s": round(steps / wall, 1),
            "steps_per_s_without_resets": round(steps / max(wall - resetting, 1e-9), 1)}


def run(cfg: WaypointBenchConfig) -> dict:
    import torch

    from pointnav_env.waypoint_env import WaypointEnv

    torch.set_num_threads(1)
    rng = np.random.default_rng(cfg.seed)
    base = WaypointEnv(cfg.split, cfg.num_scenes)
    out: dict = {}
    for noise in (0.0, 1.0):
        env = WaypointEnv(navmaps=base.navmaps, actuation_noise=noise)
        out[f"random_noise_{noise:g}"] = _loop(env, cfg.steps, lambda _o: int(rng.integers(3)),
                                               f"random, noise {noise:g}")
    from agents.learned_policy import SHIPPED, load_policy_model

    if SHIPPED.exists():
        model = load_policy_model()
        env = WaypointEnv(navmaps=base.navmaps, actuation_noise=1.0)
        out["ppo_policy_noise_1"] = _loop(
            env, cfg.policy_steps, lambda o: int(model.predict(o, deterministic=True)[0]),
            "shipped PPO policy")
    out.update(_mapnav(cfg, rng))
    return out


def _mapnav(cfg: WaypointBenchConfig, rng: np.random.Generator) -> dict:
    import gymnasium as gym

    import agents  # noqa: F401  (registers IndoMapNav-v0)
    from pointnav_env.scene_sets import split_scene_ids

    out = {}
    for noise in (0.0, 1.0):
        env = gym.make("IndoMapNav-v0", split=cfg.split, num_scenes=cfg.num_scenes,
                       actuation_noise=noise, odometry_noise=noise, scene_cache=cfg.num_scenes)
        for sid in split_scene_ids(cfg.split, cfg.num_scenes, "v1"):  # build every house first
            env.unwrapped.sim.load_scene(sid)
        out[f"mapnav_random_noise_{noise:g}"] = _loop(
            env, cfg.mapnav_steps, lambda _o: int(rng.choice([1, 2, 3], p=[0.6, 0.2, 0.2])),
            f"IndoMapNav-v0, noise {noise:g}")
        env.close()
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_dataclass_args(p, WaypointBenchConfig())
    cfg = config_from_args(WaypointBenchConfig, p.parse_args(argv))
    results = run(cfg)
    write_json(cfg.out, {"provenance": provenance(asdict(cfg)), **results})
    for k, v in results.items():
        print(f"{k:22s} {v['steps_per_s']:9.1f} steps/s ({v['steps_per_s_without_resets']:.1f} "
              f"without the {v['episodes']} resets)")
    print(f"wrote {cfg.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
