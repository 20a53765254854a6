"""Benchmark of PointNav evaluation throughput: agent steps per second with 1 and 2 workers.

``python -m experiments.bench_pointnav [--mapper indolayout] [--episodes 6] [--out results/bench_pointnav.json]``

Runs the same episodes (the main job's shipped val episodes, the first ``--episodes`` of
them) with the navigator and ``--mapper`` through :func:`experiments.pointnav_runner.run_tasks`
once per worker count, side by side in one run, and reports agent steps per second (render +
mapper + navigator; worker start-up and the first episode's warm-up excluded by timing from
the first finished episode) and their ratio. Workers split the machine's cores between their
torch threads, as ``experiments.pointnav --workers`` does.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import asdict, dataclass, replace

from experiments.pointnav_runner import RunSpec, run_tasks, sensors_for
from pointnav_env.episodes import load_episodes
from pointnav_env.provenance import provenance, write_json
from pointnav_env.shipped_episodes import shipped_episode_file


@dataclass
class PointNavBenchConfig:
    mapper: str = "indolayout"
    episodes: int = 6
    workers: tuple[int, ...] = (1, 2)
    max_steps: int = 120
    out: str = "results/bench_pointnav.json"


def measure(cfg: PointNavBenchConfig, workers: int, episodes: list) -> dict[str, float]:
    """Steps per second of ``cfg.mapper``'s agent over ``episodes`` with ``workers``."""
    env_kwargs = {"split": "val", "episodes": episodes, "sensors": sensors_for([cfg.mapper])}
    spec = RunSpec(env_kwargs, {}, 0, cfg.max_steps)
    # one warm-up episode per worker (numba, GL and model start-up), not timed
    warm = [(cfg.mapper, e.to_dict(), False) for e in episodes[:workers]]
    timed = [(cfg.mapper, e.to_dict(), False) for e in episodes]
    steps, t0 = 0, None
    for k, rec in enumerate(run_tasks(warm + timed, spec, workers)):
        if k == len(warm) - 1:
            t0 = time.perf_counter()
        elif k >= len(warm):
            steps += int(rec["steps"])
    seconds = time.perf_counter() - t0
    return {"workers": workers, "steps": steps, "seconds": seconds, "steps_per_s": steps / seconds}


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
    a = p.parse_args(argv)
    cfg = PointNavBenchConfig(a.mapper, a.episodes, d.workers, a.max_steps, a.out)
    eps = load_episodes(shipped_episode_file("val", 10, 4, 0))
    eps = (eps * (1 + (cfg.episodes + 2) // len(eps)))[:cfg.episodes + 2]
    eps = [replace(e, episode_id=str(i)) for i, e in enumerate(eps)]
    rows = [measure(cfg, w, eps) for w in cfg.workers]
    ratio = rows[-1]["steps_per_s"] / rows[0]["steps_per_s"]
    for r in rows:
        print(f"{r['workers']} worker(s): {r['steps_per_s']:.1f} steps/s "
              f"({r['steps']} steps in {r['seconds']:.1f} s)")
    print(f"{cfg.workers[-1]} workers / 1: {ratio:.2f}x")
    write_json(cfg.out, {"rows": rows, "ratio": ratio, **provenance(asdict(cfg))})
    print(f"wrote {cfg.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
