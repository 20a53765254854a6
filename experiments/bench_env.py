"""Benchmark of IndoPointNav-v0: steps per second and where a step's time goes.

``python -m experiments.bench_env [--steps 300] [--out results/bench_env.json]``

Measures a single env with RGB at 128 and 256 px, the cost of each optional sensor added to
RGB at 128 px, and the share of a step spent rendering. Then, in interleaved rounds (so that
the machine's drift hits every setting alike; medians over the rounds): RGB at 128 px in one
process and ``AsyncVectorEnv`` x 2 with both render engines (``flat``, the default, and
``pyrender``'s own loop), and, as an outside reference, Miniworld's Maze at 128 px in one
process (``pip install -e '.[bench]'`` or ``pip install miniworld``; skipped with the
command when absent).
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
    rounds: int = 5
    round_steps: int = 400
    out: str = "results/bench_env.json"


ENGINES = ("flat", "pyrender")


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


def _vector(cfg: EnvBenchConfig, n_envs: int, engine: str = "flat"):
    """A reset ``AsyncVectorEnv`` of ``n_envs`` RGB envs rendering with ``engine``."""
    fns = [functools.partial(_engine_env, engine, split=cfg.split, num_scenes=cfg.num_scenes,
                             sensors=BASE) for _ in range(n_envs)]
    venv = gym.vector.AsyncVectorEnv(fns, context="spawn")  # this process already has GL
    venv.reset(seed=[cfg.seed + i for i in range(n_envs)])
    return venv


def _steps_per_s(env, steps: int, rng: np.random.Generator) -> float:
    """Env steps per second of ``steps`` random actions (a vector env: summed over its
    envs, which reset themselves)."""
    n = getattr(env, "num_envs", None)
    t0 = time.perf_counter()
    for _ in range(steps if n is None else steps // n):
        if n is None:
            _, _, term, trunc, _ = env.step(int(_actions(rng, 1)[0]))
            if term or trunc:
                env.reset()
        else:
            env.step(_actions(rng, n))
    return steps / (time.perf_counter() - t0)


def _miniworld_worker(seed: int, conn) -> None:
    """Serve ``steps`` -> Miniworld Maze steps/s over ``conn`` until None arrives."""
    try:
        import pyglet

        pyglet.options["headless"] = True  # EGL, no display
        import miniworld
    except ImportError as e:
        conn.send({"skipped": f"{e}; pip install miniworld"})
        return
    env = gym.make("MiniWorld-Maze-v0", obs_width=128, obs_height=128)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    conn.send({"env": "MiniWorld-Maze-v0", "obs": "128 x 128 RGB",
               "version": getattr(miniworld, "__version__", "?")})
    while (steps := conn.recv()) is not None:
        acts = rng.integers(0, env.action_space.n, size=steps)
        t0 = time.perf_counter()
        for a in acts:
            _, _, term, trunc, _ = env.step(int(a))
            if term or trunc:
                env.reset()
        conn.send(steps / (time.perf_counter() - t0))
    env.close()


class _Miniworld:
    """Miniworld's Maze in a fresh process of its own (its own GL context, away from ours),
    kept alive across the rounds."""

    def __init__(self, seed: int) -> None:
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_miniworld_worker, args=(seed, child), daemon=True)
        self.proc.start()
        self.info = self.conn.recv()

    def rate(self, steps: int) -> float:
        self.conn.send(steps)
        return self.conn.recv()

    def close(self) -> None:
        if self.proc.is_alive() and "skipped" not in self.info:
            self.conn.send(None)
        self.proc.join(60)


def interleaved(cfg: EnvBenchConfig) -> dict:
    """RGB at 128 px, one env and ``AsyncVectorEnv`` x 2, with each engine, and Miniworld's
    Maze, in ``cfg.rounds`` interleaved rounds of ``cfg.round_steps`` steps: per setting the
    rates of every round, their median, and the ratios of the medians. Both engines replay the
    same episodes and actions (the frames are equal), so a round's ratio is paired; a round's
    rate still depends on what its poses see."""
    kw = {"split": cfg.split, "num_scenes": cfg.num_scenes, "sensors": BASE}
    singles = {e: _engine_env(e, **kw) for e in ENGINES}
    for env in singles.values():
        env.reset(seed=cfg.seed)
    venvs = {e: _vector(cfg, 2, e) for e in ENGINES}
    mw = _Miniworld(cfg.seed)
    # one action stream per setting, the same for both engines: they replay the same poses
    rngs = {f"{k}_{e}": np.random.default_rng(cfg.seed) for k in ("rgb_128", "async_2")
            for e in ENGINES}
    rates: dict[str, list[float]] = {}
    for _ in tqdm(range(cfg.rounds), desc="interleaved rounds", leave=False):
        for e in ENGINES:
            rates.setdefault(f"rgb_128_{e}", []).append(
                _steps_per_s(singles[e], cfg.round_steps, rngs[f"rgb_128_{e}"]))
            rates.setdefault(f"async_2_{e}", []).append(
                _steps_per_s(venvs[e], cfg.round_steps, rngs[f"async_2_{e}"]))
        if "skipped" not in mw.info:
            rates.setdefault("miniworld_maze", []).append(mw.rate(cfg.round_steps))
    for env in [*singles.values(), *venvs.values()]:
        env.close()
    mw.close()
    med = {k: round(float(np.median(v)), 1) for k, v in rates.items()}
    out = {"rounds": {k: [round(x, 1) for x in v] for k, v in rates.items()},
           "median_steps_per_s": med, "miniworld": mw.info,
           "flat_over_pyrender": {k: round(med[f"{k}_flat"] / med[f"{k}_pyrender"], 2)
                                  for k in ("rgb_128", "async_2")},
           "flat_over_pyrender_per_round": {
               k: [round(a / b, 2) for a, b in zip(rates[f"{k}_flat"], rates[f"{k}_pyrender"],
                                                    strict=True)]
               for k in ("rgb_128", "async_2")}}
    if "miniworld_maze" in med:
        out["async_2_flat_over_miniworld"] = round(med["async_2_flat"]
                                                   / med["miniworld_maze"], 2)
        out["rgb_128_flat_over_miniworld"] = round(med["rgb_128_flat"]
                                                   / med["miniworld_maze"], 2)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    d = EnvBenchConfig()
    ap.add_argument("--steps", type=int, default=d.steps)
    ap.add_argument("--num-scenes", type=int, default=d.num_scenes)
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--rounds", type=int, default=d.rounds)
    ap.add_argument("--round-steps", type=int, default=d.round_steps)
    ap.add_argument("--out", type=str, default=d.out)
    a = ap.parse_args(argv)
    cfg = EnvBenchConfig(steps=a.steps, num_scenes=a.num_scenes, seed=a.seed,
                         rounds=a.rounds, round_steps=a.round_steps, out=a.out)
    res: dict = {"provenance": provenance(asdict(cfg))}
    res["rgb_128"] = _single(cfg, 128, BASE)
    res["rgb_256"] = _single(cfg, 256, BASE)
    res["sensor_cost_at_128"] = {}
    for extra in ("depth", "local_map", "visible_map"):
        r = _single(cfg, 128, (*BASE, extra))
        r["extra_ms_per_step"] = round(r["step_median_ms"] - res["rgb_128"]["step_median_ms"], 2)
        res["sensor_cost_at_128"][extra] = r
    res["interleaved"] = interleaved(cfg)
    for k, v in res.items():
        if k != "provenance":
            print(f"{k}: {v}")
    write_json(cfg.out, res)
    print(f"saved {cfg.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
