"""Benchmark of PointNav evaluation throughput: agent steps per second with 1 and 2 workers.

``python -m experiments.bench_pointnav [--mapper indolayout] [--episodes 16]
[--backend torch|onnxruntime] [--ray [ADDRESS]] [--out results/bench_pointnav.json]``

Runs the same episodes (the main job's shipped val episodes, the first ``--episodes`` of
them) with the navigator and ``--mapper`` through :func:`experiments.pointnav_runner.run_tasks`
once per setting, side by side in one run, and reports agent steps per second (render +
mapper + navigator; worker start-up and the first episode's warm-up excluded by timing from
the first finished episode), their ratios, and how many cores the machine kept busy meanwhile
(from ``/proc/stat``: busy CPU time / wall time). The settings:

* ``1 worker``: what ``experiments.pointnav --workers 1`` does (in this process, torch with
  every core's thread, llvmpipe's default threads);
* ``1 worker, 1 thread``: one pooled worker with one torch and one llvmpipe thread;
* ``2 workers``: ``--workers 2``, the cores shared out (one thread each on 2 cores);
* with ``--ray``: ``1 Ray worker`` and ``2 Ray workers``, what ``experiments.pointnav --ray``
  does (actors with one thread each, episodes fed by scene), and Ray's overhead per task.

The ratio ``2 workers / 1 worker`` is what a user gains from ``--workers 2``; ``2 workers /
1 worker, 1 thread`` is the pool's scaling at equal threads per worker. Episodes are cut at
``--max-steps`` (default 60) so that the timed tasks are of similar length: with a few long
ones, the last episode runs alone while the other worker idles, which measures the tail, not
the throughput (6 episodes of up to 120 steps kept only 1.69 of 2 cores busy with 2 workers).
"""

from __future__ import annotations

import argparse
import functools
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from experiments.pointnav_runner import RunSpec, run_tasks, sensors_for
from pointnav_env.episodes import load_episodes
from pointnav_env.provenance import provenance, write_json
from pointnav_env.shipped_episodes import shipped_episode_file

SETTINGS = {  # name: (workers, threads per worker or None for the default, pooled)
    "1 worker": (1, None, False),
    "1 worker, 1 thread": (1, 1, True),
    "2 workers": (2, None, False),
}
RAY_SETTINGS = {"1 Ray worker": 1, "2 Ray workers": 2}  # name: actors (one thread each)


@dataclass
class PointNavBenchConfig:
    mapper: str = "indolayout"
    episodes: int = 16
    settings: tuple[str, ...] = tuple(SETTINGS)
    max_steps: int = 60
    out: str = "results/bench_pointnav.json"
    backend: str = "torch"  # the learned mapper's engine (torch | onnxruntime)
    ray: str = ""           # a Ray address: adds the Ray settings (local: a private instance)


def busy_cpu_seconds() -> float | None:
    """CPU seconds all cores spent busy since boot (``/proc/stat``: every state but idle and
    iowait); None where the file does not exist."""
    stat = Path("/proc/stat")
    if not stat.exists():
        return None
    fields = [int(v) for v in stat.read_text().split("\n", 1)[0].split()[1:]]
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0)
    return (sum(fields[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def measure(cfg: PointNavBenchConfig, setting: str, episodes: list) -> dict[str, float]:
    """Steps per second of ``cfg.mapper``'s agent over ``episodes`` in ``setting``, and the
    cores kept busy meanwhile."""
    env_kwargs = {"split": "val", "episodes": episodes, "sensors": sensors_for([cfg.mapper])}
    spec = RunSpec(env_kwargs, {}, 0, cfg.max_steps, backends={cfg.mapper: cfg.backend})
    if setting in RAY_SETTINGS:
        from experiments.ray_episodes import run_tasks_ray

        workers, threads = RAY_SETTINGS[setting], 1
        run = functools.partial(run_tasks_ray, spec=spec, address=cfg.ray, workers=workers)
    else:
        workers, threads, pooled = SETTINGS[setting]
        run = functools.partial(run_tasks, spec=spec, workers=workers, threads=threads,
                                pooled=pooled)
    # one warm-up episode per worker (numba, GL and model start-up), not timed
    warm = [(cfg.mapper, e.to_dict(), False) for e in episodes[:workers]]
    timed = [(cfg.mapper, e.to_dict(), False) for e in episodes]
    steps, t0, busy0 = 0, None, None
    for k, rec in enumerate(run(warm + timed)):
        if k == len(warm) - 1:
            t0, busy0 = time.perf_counter(), busy_cpu_seconds()
        elif k >= len(warm):
            steps += int(rec["steps"])
    seconds = time.perf_counter() - t0
    busy1 = busy_cpu_seconds()
    cores = (busy1 - busy0) / seconds if busy0 is not None and busy1 is not None else None
    return {"setting": setting, "workers": workers, "threads_per_worker": threads,
            "steps": steps, "seconds": seconds, "steps_per_s": steps / seconds,
            "cores_busy": cores}


class Echo:
    """A Ray actor that returns its task (Ray's own cost per task)."""

    def run(self, task):
        return task


def ray_task_overhead_ms(tasks: int = 400) -> float:
    """Milliseconds per no-op task through :func:`experiments.ray_pool.run_on_actors` with
    2 actors (actor start-up excluded: the first 2 tasks are not timed)."""
    from experiments.ray_pool import run_on_actors

    t0, k = None, 0
    for k, _ in enumerate(run_on_actors(Echo, (), list(range(tasks + 2)), 2)):
        if k == 1:
            t0 = time.perf_counter()
    return 1000 * (time.perf_counter() - t0) / (k - 1)


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    p = argparse.ArgumentParser(prog="python -m experiments.bench_pointnav",
                                description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    d = PointNavBenchConfig()
    p.add_argument("--mapper", default=d.mapper)
    p.add_argument("--episodes", type=int, default=d.episodes, help="timed episodes per setting")
    p.add_argument("--max-steps", type=int, default=d.max_steps, help="steps per episode at most")
    p.add_argument("--out", default=d.out)
    p.add_argument("--backend", default=d.backend, choices=("torch", "onnxruntime"),
                   help="the learned mapper's engine")
    p.add_argument("--ray", nargs="?", const="local", default="", metavar="ADDRESS",
                   help="also time 1 and 2 Ray actors (default address: local, a private "
                        "Ray instance), and Ray's overhead per task")
    a = p.parse_args(argv)
    settings = d.settings + (tuple(RAY_SETTINGS) if a.ray else ())
    cfg = PointNavBenchConfig(a.mapper, a.episodes, settings, a.max_steps, a.out, a.backend,
                              a.ray)
    overhead = None
    if cfg.ray:
        from experiments.ray_pool import connect

        connect(cfg.ray)
        overhead = ray_task_overhead_ms()
        print(f"Ray: {overhead:.2f} ms per task (a no-op task's round trip through the "
              "actor queue, 2 actors)")
    eps = load_episodes(shipped_episode_file("val", 10, 4, 0))
    eps = (eps * (1 + (cfg.episodes + 2) // len(eps)))[:cfg.episodes + 2]
    eps = [replace(e, episode_id=str(i)) for i, e in enumerate(eps)]
    rows = {name: measure(cfg, name, eps) for name in cfg.settings}
    for r in rows.values():
        busy = f", {r['cores_busy']:.2f} of {os.cpu_count()} cores busy" \
            if r["cores_busy"] is not None else ""
        print(f"{r['setting']}: {r['steps_per_s']:.1f} steps/s ({r['steps']} steps in "
              f"{r['seconds']:.1f} s{busy})")
    rate = {k: r["steps_per_s"] for k, r in rows.items()}
    ratios = {"2 workers / 1 worker": rate["2 workers"] / rate["1 worker"],
              "2 workers / 1 worker, 1 thread": rate["2 workers"] / rate["1 worker, 1 thread"]}
    if cfg.ray:
        ratios["2 Ray workers / 2 workers"] = rate["2 Ray workers"] / rate["2 workers"]
        ratios["1 Ray worker / 1 worker, 1 thread"] = (rate["1 Ray worker"]
                                                       / rate["1 worker, 1 thread"])
    for k, v in ratios.items():
        print(f"{k}: {v:.2f}x")
    write_json(cfg.out, {"rows": list(rows.values()), "ratios": ratios,
                         "ratio": ratios["2 workers / 1 worker"],
                         "ray_task_overhead_ms": overhead, **provenance(asdict(cfg))})
    print(f"wrote {cfg.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
