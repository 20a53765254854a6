"""Soak test of ``IndoPointNav-v0`` under Gymnasium's ``AsyncVectorEnv`` (spawn, shared
memory): as many steps as the shipped PPO baseline took in 10 minutes, then ``close()``, then
a check that nothing is left behind.

    python -m experiments.soak_vector [--minutes 10] [--out results/soak]

The envs are the PPO baseline's (:func:`experiments.train_e2e.make_env`: RGB at the shipped
policy's 64 px, STOP by rule, 20 train houses); the step count is ``--minutes`` times the
shipped policy's measured training rate (``agents/weights/e2e_ppo.json``: env steps per
second with 2 envs, PPO updates included), unless ``--steps`` is given. Actions are random.
A short run first makes what multiprocessing keeps for the life of the process (its
shared-memory heap arenas, the resource tracker's pipe); leftovers are counted against the
state after it.

Every ``--every`` steps it records each worker's resident memory and open files and the
vector env's steps per second. After ``close()`` and dropping the env object it checks that
no child process is left (multiprocessing's resource tracker aside: it lives as long as this
process, by design), that every worker's pid is gone, that ``/dev/shm`` holds nothing new
and that this process has no more open files than before. It also fails (exit 1) when a
worker's memory grows more than ``--rss-limit`` after the first tenth of the steps, or
steps/s (median of the last tenth of the samples) falls more than ``--rate-limit`` below the
second tenth's. Writes ``vector.json`` and ``vector.png``.
"""

from __future__ import annotations

import argparse
import functools
import gc
import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.cli import add_dataclass_args, config_from_args
from experiments.process_probe import (
    live_children,
    process_sample,
    shared_memory_entries,
)
from pointnav_env.provenance import provenance, write_json


@dataclass
class VectorSoakConfig:
    minutes: float = 10.0
    steps: int = 0  # 0: minutes x the shipped PPO's measured steps/s
    n_envs: int = 2
    image_size: int = 64
    every: int = 2000
    seed: int = 0
    rss_limit: float = 0.10
    rate_limit: float = 0.20
    out: str = "results/soak"


def ppo_steps(minutes: float) -> tuple[int, float]:
    """(env steps the shipped PPO baseline takes in ``minutes``, its steps/s), from its
    training summary."""
    from agents.learned_policy import WEIGHTS

    rate = float(json.loads((WEIGHTS / "e2e_ppo.json").read_text())["steps_per_second"])
    return int(round(rate * 60 * minutes)), rate


def make_vector_env(cfg: VectorSoakConfig):
    import gymnasium as gym

    from experiments.train_e2e import E2EConfig, make_env

    e2e = E2EConfig(n_envs=cfg.n_envs, image_size=cfg.image_size, seed=cfg.seed)
    fns = [functools.partial(make_env, e2e, rank) for rank in range(cfg.n_envs)]
    return gym.vector.AsyncVectorEnv(fns, shared_memory=True, context="spawn")


def _worker_samples(pids: list[int]) -> dict[str, float]:
    rows = [process_sample(pid) for pid in pids]
    return {"worker_rss_mb": max(r["rss_mb"] for r in rows),
            "worker_fds": max(r["fds"] for r in rows)}


def step_through(venv, total: int, every: int, seed: int, progress: bool = True
                 ) -> list[dict[str, float]]:
    """Random actions for ``total`` steps of the vector env (each step moves every env);
    a sample of the workers and the rate every ``every`` steps."""
    from tqdm import tqdm

    pids = [p.pid for p in venv.processes]
    venv.reset(seed=seed)
    venv.action_space.seed(seed)
    samples, t0, done = [], time.perf_counter(), 0
    with tqdm(total=total, desc="vector env steps", unit="step", disable=not progress) as bar:
        while done < total:
            n = min(every, total - done)
            t = time.perf_counter()
            for _ in range(0, n, venv.num_envs):
                venv.step(venv.action_space.sample())
            done += n
            bar.update(n)
            samples.append({"steps": done, "steps_per_s": n / (time.perf_counter() - t),
                            "elapsed_s": time.perf_counter() - t0, **_worker_samples(pids)})
    return samples


def leftovers(pids: list[int], shm_before: set[str], fds_before: int) -> dict[str, Any]:
    """What ``close()`` left behind: live children, worker pids still running, new
    ``/dev/shm`` entries and this process's extra open files."""
    import psutil

    time.sleep(1.0)  # let the OS reap the workers
    running = [p for p in pids if psutil.pid_exists(p)
               and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
    return {"children": [c.pid for c in live_children()], "workers_running": running,
            "new_shm": sorted(shared_memory_entries() - shm_before),
            "extra_fds": process_sample()["fds"] - fds_before}


def checks(samples: list[dict], left: dict[str, Any], cfg: VectorSoakConfig) -> dict:
    """The limits, each {value, limit, ok}."""
    k = max(1, len(samples) // 10)
    base = samples[k - 1]["worker_rss_mb"]
    growth = samples[-1]["worker_rss_mb"] / base - 1
    head = np.median([s["steps_per_s"] for s in samples[k:2 * k]] or [samples[0]["steps_per_s"]])
    drop = 1 - np.median([s["steps_per_s"] for s in samples[-k:]]) / head
    out = {"worker_rss_growth": {"value": growth, "limit": cfg.rss_limit,
                                 "ok": growth <= cfg.rss_limit},
           "rate_drop": {"value": float(drop), "limit": cfg.rate_limit,
                         "ok": drop <= cfg.rate_limit}}
    for key in ("children", "workers_running", "new_shm"):
        out[f"left_{key}"] = {"value": len(left[key]), "limit": 0, "ok": not left[key]}
    out["left_extra_fds"] = {"value": left["extra_fds"], "limit": 0, "ok": left["extra_fds"] <= 0}
    return out


def plot(samples: list[dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pointnav_env.png import write_figure

    x = [s["steps"] for s in samples]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    axes[0].plot(x, [s["worker_rss_mb"] for s in samples], marker="o", ms=3)
    axes[0].set_title("largest worker's resident memory (MiB)", fontsize=10)
    axes[1].plot(x, [s["steps_per_s"] for s in samples], marker="o", ms=3)
    axes[1].set_title("vector env steps / s", fontsize=10)
    for ax in axes:
        ax.set_xlabel("steps")
    fig.tight_layout()
    out = write_figure(fig, path, dpi=80)
    plt.close(fig)
    return out


def soak_once(cfg: VectorSoakConfig, total: int, every: int, progress: bool = True
              ) -> tuple[list[dict], list[int], dict[str, Any]]:
    """Make the vector env, step it ``total`` steps, ``close()`` it. Returns the samples,
    the workers' pids, and what was still held right after ``close()`` (the env object
    alive: its shared-memory arrays keep their semaphores until it is dropped)."""
    shm, fds = shared_memory_entries(), process_sample()["fds"]
    venv = make_vector_env(cfg)
    pids = [proc.pid for proc in venv.processes]
    samples = step_through(venv, total, every, cfg.seed, progress)
    venv.close()
    return samples, pids, leftovers(pids, shm, fds)


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    p = argparse.ArgumentParser(prog="python -m experiments.soak_vector",
                                description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_dataclass_args(p, VectorSoakConfig())
    cfg = config_from_args(VectorSoakConfig, p.parse_args(argv))
    total, ppo_rate = (cfg.steps, None) if cfg.steps > 0 else ppo_steps(cfg.minutes)
    # a short first run: multiprocessing keeps a few things for the process's lifetime
    # (its shared-memory heap arenas, the resource tracker's pipe), made on first use
    soak_once(cfg, 4 * cfg.n_envs, 4 * cfg.n_envs, progress=False)
    gc.collect()
    shm_before, fds_before = shared_memory_entries(), process_sample()["fds"]
    t0 = time.perf_counter()
    samples, pids, at_close = soak_once(cfg, total, cfg.every)
    gc.collect()  # the env object is gone: everything it held must be released
    left = leftovers(pids, shm_before, fds_before)
    result = {"steps": total, "ppo_steps_per_s": ppo_rate, "samples": samples,
              "held_right_after_close": at_close, "leftovers": left,
              "checks": checks(samples, left, cfg), "total_seconds": time.perf_counter() - t0}
    out = Path(cfg.out)
    write_json(out / "vector.json", {**result, **provenance(asdict(cfg))})
    plot(samples, out / "vector.png")
    for k, c in result["checks"].items():
        print(f"{'ok  ' if c['ok'] else 'FAIL'} {k}: {c['value']:.3g} (limit {c['limit']})")
    print(f"right after close(), before the env object was dropped: "
          f"{len(at_close['new_shm'])} shared-memory semaphores, "
          f"{at_close['extra_fds']} extra open files")
    print(f"wrote {out / 'vector.json'} and {out / 'vector.png'} "
          f"({result['total_seconds'] / 60:.1f} min)")
    return 0 if all(c["ok"] for c in result["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
