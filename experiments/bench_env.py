"""Benchmark of IndoPointNav-v0: steps per second and where a step's time goes.

``python -m experiments.bench_env [--steps 300] [--out results/bench_env.json]``

Measures a single env with RGB at 128 and 256 px, the cost of each optional sensor added to
RGB at 128 px, ``AsyncVectorEnv`` with 2 workers, and the share of a step spent rendering;
RGB at 128 px and ``AsyncVectorEnv`` x 2 with both render engines (``flat``, the default, and
``pyrender``'s own loop) in the same run; and, as an outside reference, Miniworld's Maze at
128 px in one process (``pip install miniworld``; skipped with the command when absent).
Random actions (forward-biased, like an exploring agent); resets are excluded from the step
times but counted in the steps-per-second figures.
"""

from __future__ import annotations

import argparse
import functools
import multiprocessing as mp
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
    miniworld_steps: int = 2000
    out: str = "results/bench_env.json"


def _engine_env(engine: str, **kwargs):
    """``IndoPointNav-v0`` whose renderer uses ``engine`` (picklable for AsyncVectorEnv)."""
    env = gym.make("IndoPointNav-v0", **kwargs)
    env.unwrapped.sim.renderer.engine = engine
    return env


def _actions(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.choice([1, 2, 3], size=n, p=[0.6, 0.2, 0.2])


def _single(cfg: EnvBenchConfig, size: int, sensors: tuple[str, ...],
            engine: str = "flat") -> dict:
    env = _engine_env(engine, split=cfg.split, num_scenes=cfg.num_scenes, image_size=size,
                      sensors=sensors)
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
                  desc=f"{size}px {sensors[-1]} {engine}", leave=False):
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


def _vector(cfg: EnvBenchConfig, n_envs: int, engine: str = "flat") -> dict:
    fns = [functools.partial(_engine_env, engine, split=cfg.split, num_scenes=cfg.num_scenes,
                             sensors=BASE) for _ in range(n_envs)]
    venv = gym.vector.AsyncVectorEnv(fns, context="spawn")  # this process already has GL
    venv.reset(seed=[cfg.seed + i for i in range(n_envs)])
    rng = np.random.default_rng(cfg.seed)
    n = cfg.steps // n_envs
    t0 = time.perf_counter()
    for _ in tqdm(range(n), desc=f"async x{n_envs} {engine}", leave=False):
        venv.step(_actions(rng, n_envs))
    wall = time.perf_counter() - t0
    venv.close()
    return {"envs": n_envs, "steps_per_s_total": round(n * n_envs / wall, 1)}


def _miniworld_worker(steps: int, seed: int, q) -> None:
    try:
        import pyglet

        pyglet.options["headless"] = True  # EGL, no display
        import miniworld
    except ImportError as e:
        q.put({"skipped": f"{e}; pip install miniworld"})
        return
    env = gym.make("MiniWorld-Maze-v0", obs_width=128, obs_height=128)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    acts = rng.integers(0, env.action_space.n, size=steps)
    t0 = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(int(a))
        if term or trunc:
            env.reset()
    wall = time.perf_counter() - t0
    env.close()
    q.put({"env": "MiniWorld-Maze-v0", "obs": "128 x 128 RGB", "version":
           getattr(miniworld, "__version__", "?"), "steps_per_s": round(steps / wall, 1)})


def _miniworld(cfg: EnvBenchConfig) -> dict:
    """Miniworld's Maze in one fresh process (its own GL context, away from ours)."""
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_miniworld_worker, args=(cfg.miniworld_steps, cfg.seed, q))
    p.start()
    out = q.get(timeout=600)
    p.join(60)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    d = EnvBenchConfig()
    ap.add_argument("--steps", type=int, default=d.steps)
    ap.add_argument("--num-scenes", type=int, default=d.num_scenes)
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--miniworld-steps", type=int, default=d.miniworld_steps)
    ap.add_argument("--out", type=str, default=d.out)
    a = ap.parse_args(argv)
    cfg = EnvBenchConfig(steps=a.steps, num_scenes=a.num_scenes, seed=a.seed,
                         miniworld_steps=a.miniworld_steps, out=a.out)
    res: dict = {"provenance": provenance(asdict(cfg))}
    res["rgb_128"] = _single(cfg, 128, BASE)
    res["rgb_256"] = _single(cfg, 256, BASE)
    res["sensor_cost_at_128"] = {}
    for extra in ("depth", "local_map", "visible_map"):
        r = _single(cfg, 128, (*BASE, extra))
        r["extra_ms_per_step"] = round(r["step_median_ms"] - res["rgb_128"]["step_median_ms"], 2)
        res["sensor_cost_at_128"][extra] = r
    res["async_2"] = _vector(cfg, 2)
    res["engine_pyrender"] = {"rgb_128": _single(cfg, 128, BASE, "pyrender"),
                              "async_2": _vector(cfg, 2, "pyrender")}
    res["flat_over_pyrender"] = {
        "rgb_128": round(res["rgb_128"]["steps_per_s"]
                         / res["engine_pyrender"]["rgb_128"]["steps_per_s"], 2),
        "async_2": round(res["async_2"]["steps_per_s_total"]
                         / res["engine_pyrender"]["async_2"]["steps_per_s_total"], 2)}
    res["miniworld_maze"] = _miniworld(cfg)
    if "steps_per_s" in res["miniworld_maze"]:
        res["async_2_over_miniworld"] = round(res["async_2"]["steps_per_s_total"]
                                              / res["miniworld_maze"]["steps_per_s"], 2)
    for k, v in res.items():
        if k != "provenance":
            print(f"{k}: {v}")
    write_json(cfg.out, res)
    print(f"saved {cfg.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
