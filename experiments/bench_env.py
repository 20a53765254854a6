"""Benchmark of IndoPointNav-v0: steps per second and where a step's time goes.

``python -m experiments.bench_env [--steps 300] [--out results/bench_env.json]``

Measures a single env with RGB at 128 and 256 px, the cost of each optional sensor added to
RGB at 128 px, ``AsyncVectorEnv`` with 2 workers, and the share of a step spent rendering.
Random actions (forward-biased, like an exploring agent); resets are excluded from the step
times but counted in the steps-per-second figures.
"""

from __future__ import annotations

import argparse
import functools
import time
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import pointnav_env  # noqa: F401
from pointnav_env.provenance import provenance, write_json

BASE = ("rgb", "pointgoal_with_gps_compass", "pose")


@dataclass
class EnvBenchConfig:
    steps: int = 300
    split: str = "val"
    num_scenes: int = 2
    seed: int = 0
    out: str = "results/bench_env.json"


def _actions(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.choice([1, 2, 3], size=n, p=[0.6, 0.2, 0.2])


def _single(cfg: EnvBenchConfig, size: int, sensors: tuple[str, ...]) -> dict:
    env = gym.make("IndoPointNav-v0", split=cfg.split, num_scenes=cfg.num_scenes,
                   image_size=size, sensors=sensors)
    env.reset(seed=cfg.seed)
    sim = env.unwrapped.sim
    render_time = [0.0]
    original = sim.renderer.render

    def timed(*a, **k):
        t = time.perf_counter()
        out = original(*a, **k)
        render_time[0] += time.perf_counter() - t
        return out

    sim.renderer.render = timed
    step_times = []
    t0 = time.perf_counter()
    for a in tqdm(_actions(np.random.default_rng(cfg.seed), cfg.steps),
                  desc=f"{size}px {sensors[-1]}", leave=False):
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(int(a))
        step_times.append(time.perf_counter() - t)
        if term or trunc:
            env.reset()
    wall = time.perf_counter() - t0
    env.close()
    return {"steps_per_s": round(cfg.steps / wall, 1),
            "step_median_ms": round(1000 * float(np.median(step_times)), 2),
            "render_share_of_step_time": round(render_time[0] / sum(step_times), 3)}


def _vector(cfg: EnvBenchConfig, n_envs: int) -> dict:
    fns = [functools.partial(gym.make, "pointnav_env:IndoPointNav-v0", split=cfg.split,
                             num_scenes=cfg.num_scenes, sensors=BASE) for _ in range(n_envs)]
    venv = gym.vector.AsyncVectorEnv(fns, context="spawn")  # this process already has GL
    venv.reset(seed=[cfg.seed + i for i in range(n_envs)])
    rng = np.random.default_rng(cfg.seed)
    n = cfg.steps // n_envs
    t0 = time.perf_counter()
    for _ in tqdm(range(n), desc=f"async x{n_envs}", leave=False):
        venv.step(_actions(rng, n_envs))
    wall = time.perf_counter() - t0
    venv.close()
    return {"envs": n_envs, "steps_per_s_total": round(n * n_envs / wall, 1)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    d = EnvBenchConfig()
    ap.add_argument("--steps", type=int, default=d.steps)
    ap.add_argument("--num-scenes", type=int, default=d.num_scenes)
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--out", type=str, default=d.out)
    a = ap.parse_args(argv)
    cfg = EnvBenchConfig(steps=a.steps, num_scenes=a.num_scenes, seed=a.seed, out=a.out)
    res: dict = {"provenance": provenance(asdict(cfg))}
    res["rgb_128"] = _single(cfg, 128, BASE)
    res["rgb_256"] = _single(cfg, 256, BASE)
    res["sensor_cost_at_128"] = {}
    for extra in ("depth", "local_map", "visible_map"):
        r = _single(cfg, 128, (*BASE, extra))
        r["extra_ms_per_step"] = round(r["step_median_ms"] - res["rgb_128"]["step_median_ms"], 2)
        res["sensor_cost_at_128"][extra] = r
    res["async_2"] = _vector(cfg, 2)
    for k, v in res.items():
        if k != "provenance":
            print(f"{k}: {v}")
    write_json(cfg.out, res)
    print(f"saved {cfg.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
