"""Soak test: one process plays the same PointNav episodes over and over, across several
houses, with random actions and with the IndoLayout agent, and watches for leaks.

    python -m experiments.soak [--houses 8] [--rounds 10] [--out results/soak]

Each round plays one episode per house (train split, round-robin), first with random actions
(forward / left / right, never STOP) and then with the navigator and ``--mapper``, each for
``--max-steps`` steps at most. The bundle cache holds 4 houses, so with more houses every
round rebuilds every house and re-uploads it to the GL context: what a long evaluation or
RL run over many houses does. Since every round does identical work, rounds compare
directly. After each round it records the process's resident memory, open file descriptors,
threads, live Python objects, GL contexts, open renderers and the meshes / textures
resident in the GL context, and both agents' steps per second (env.step + agent.act, resets
excluded for random actions; the agent's episode after the random one in the same house).

It writes ``soak.json`` (every sample, the checks, provenance) and ``soak.png``, and exits 1
when a check fails: resident memory more than ``--rss-limit`` (10 %) above its level after
the ``--warmup-rounds``; either agent's steps/s (median of the last third of the rounds after
warm-up) more than ``--rate-limit`` (20 %) below its first third's (medians: a round's rate
varies by about 10 % on this 2-core machine with identical work); more open file descriptors,
GL meshes or GL textures at the end than after warm-up; more than one GL context or open
renderer.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.cli import add_dataclass_args, config_from_args
from experiments.process_probe import this_process_sample
from pointnav_env.provenance import provenance, write_json

RANDOM = "random"


@dataclass
class SoakConfig:
    houses: int = 8
    rounds: int = 12
    warmup_rounds: int = 2
    max_steps: int = 100
    split: str = "train"
    world: str = "v1"
    mapper: str = "indolayout"
    backend: str = "torch"
    seed: int = 0
    rss_limit: float = 0.10
    rate_limit: float = 0.20
    out: str = "results/soak"


def soak_episodes(cfg: SoakConfig) -> list:
    """One episode per house of the split's first ``cfg.houses`` houses."""
    from pointnav_env.episode_sampling import generate_split_episodes

    eps = generate_split_episodes(cfg.split, math.ceil(cfg.houses / 3), num_scenes=cfg.houses,
                                  seed=cfg.seed, progress=False, world=cfg.world)
    first: dict[str, Any] = {}
    for e in eps:
        first.setdefault(e.scene_id, e)
    return list(first.values())


def random_episode(env, episode, seed: int, max_steps: int) -> tuple[int, float]:
    """Random forward / left / right actions for ``max_steps``; (steps, seconds stepping)."""
    env.reset(seed=seed, options={"episode": episode})
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    steps = 0
    for _ in range(max_steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(1, 4)))
        steps += 1
        if term or trunc:
            break
    return steps, time.perf_counter() - t0


def play_round(env, agent, episodes: list, cfg: SoakConfig) -> dict[str, float]:
    """One episode per house with each agent; steps/s per agent and seconds in resets."""
    from experiments.pointnav_runner import episode_seed, run_episode

    steps = {RANDOM: 0, cfg.mapper: 0}
    seconds = {RANDOM: 0.0, cfg.mapper: 0.0}
    mapper_ms = []
    t_round = time.perf_counter()
    for ep in episodes:
        n, s = random_episode(env, ep, episode_seed(cfg.seed, ep), cfg.max_steps)
        steps[RANDOM] += n
        seconds[RANDOM] += s
        t0 = time.perf_counter()
        rec = run_episode(env, agent, ep, cfg.max_steps, seed=cfg.seed)
        seconds[cfg.mapper] += time.perf_counter() - t0
        steps[cfg.mapper] += int(rec["steps"])
        mapper_ms.append(rec.get("mapper_ms_median", math.nan))
    wall = time.perf_counter() - t_round
    return {**{f"steps_per_s/{k}": steps[k] / seconds[k] for k in steps},
            "mapper_ms_median": float(np.nanmedian(mapper_ms)),
            "round_seconds": wall, "reset_seconds": wall - sum(seconds.values()),
            "episodes": 2 * len(episodes)}


def _median(rows: list[dict], key: str) -> float:
    return float(np.median([r[key] for r in rows]))


def checks(samples: list[dict], cfg: SoakConfig) -> dict[str, dict[str, Any]]:
    """The soak's limits, each {value, limit, ok}, from the per-round ``samples`` (sample 0
    is before the first round; sample k after round k)."""
    base, last = samples[cfg.warmup_rounds], samples[-1]
    measured = samples[cfg.warmup_rounds + 1:]
    third = max(1, len(measured) // 3)
    head, tail = measured[:third], measured[-third:]
    out: dict[str, dict[str, Any]] = {}
    growth = last["rss_mb"] / base["rss_mb"] - 1
    out["rss_growth"] = {"value": growth, "limit": cfg.rss_limit, "ok": growth <= cfg.rss_limit}
    for agent in (RANDOM, cfg.mapper):
        key = f"steps_per_s/{agent}"
        drop = 1 - _median(tail, key) / _median(head, key)
        out[f"rate_drop/{agent}"] = {"value": drop, "limit": cfg.rate_limit,
                                     "ok": drop <= cfg.rate_limit}
    for key in ("fds", "gl_meshes", "gl_textures"):
        out[f"{key}_growth"] = {"value": last[key] - base[key], "limit": 0,
                                "ok": last[key] <= base[key]}
    for key in ("contexts", "renderers_open"):
        worst = max(s[key] for s in samples)
        out[f"max_{key}"] = {"value": worst, "limit": 1, "ok": worst <= 1}
    return out


def plot(samples: list[dict], cfg: SoakConfig, path: Path) -> Path:
    """Memory, speed, handles and GL residency against episodes played (warm-up shaded)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pointnav_env.png import write_figure

    samples = [dict(s) for s in samples]  # (relative rates are added to copies)
    x = np.cumsum([s.get("episodes", 0) for s in samples])
    fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
    first = samples[cfg.warmup_rounds + 1]
    for s in samples[1:]:
        for agent in (RANDOM, cfg.mapper):
            s[f"relative/{agent} ({first[f'steps_per_s/{agent}']:.0f}/s)"] = \
                s[f"steps_per_s/{agent}"] / first[f"steps_per_s/{agent}"]
    rel = [k for k in samples[1] if k.startswith("relative/")]
    panels = [("resident memory (MiB)", ["rss_mb"]),
              ("steps / s, relative to the first round after warm-up", rel),
              ("open files, threads", ["fds", "threads"]),
              ("resident in the GL context", ["gl_meshes", "gl_textures"])]
    for ax, (title, keys) in zip(axes.ravel(), panels, strict=True):
        for key in keys:
            pts = [(xi, s[key]) for xi, s in zip(x, samples, strict=True) if key in s]
            ax.plot(*zip(*pts, strict=True), marker="o", ms=3, label=key.split("/", 1)[-1])
        ax.axvspan(0, x[cfg.warmup_rounds], color="0.9", zorder=0)
        ax.set_title(title, fontsize=10)
        ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("episodes played (warm-up shaded)")
    fig.suptitle(f"soak: {cfg.houses} houses x {cfg.rounds} rounds, one process", fontsize=11)
    fig.tight_layout()
    out = write_figure(fig, path, dpi=80)
    plt.close(fig)
    return out


def make_env_and_agent(cfg: SoakConfig):
    import gymnasium as gym

    import pointnav_env  # noqa: F401 - registers the env
    from experiments.pointnav_runner import RunSpec, build_agent, sensors_for

    episodes = soak_episodes(cfg)
    env = gym.make("IndoPointNav-v0", split=cfg.split, num_scenes=cfg.houses, world=cfg.world,
                   episodes=episodes, sensors=sensors_for([cfg.mapper]),
                   max_episode_steps=cfg.max_steps, disable_env_checker=True)
    spec = RunSpec({}, {}, cfg.seed, cfg.max_steps, backends={cfg.mapper: cfg.backend})
    return env, build_agent(cfg.mapper, spec), episodes


def run(cfg: SoakConfig) -> dict[str, Any]:
    """Play the rounds; returns the samples and the checks."""
    from tqdm import tqdm

    if cfg.rounds < cfg.warmup_rounds + 6:
        raise ValueError(f"--rounds must be at least --warmup-rounds + 6 "
                         f"({cfg.warmup_rounds + 6}): the first third of the rounds after "
                         f"warm-up is compared with the last third")
    env, agent, episodes = make_env_and_agent(cfg)
    samples = [{**this_process_sample(), "episodes": 0}]
    t0 = time.perf_counter()
    for _ in tqdm(range(cfg.rounds), desc="soak rounds", unit="round"):
        rates = play_round(env, agent, episodes, cfg)
        samples.append({**rates, **this_process_sample(),
                        "elapsed_s": time.perf_counter() - t0})
        tqdm.write(f"rss {samples[-1]['rss_mb']:.0f} MiB, fds {samples[-1]['fds']}, "
                   f"gl meshes {samples[-1]['gl_meshes']}, "
                   + ", ".join(f"{k.split('/')[1]} {v:.1f} steps/s"
                               for k, v in rates.items() if k.startswith("steps_per_s")))
    env.close()
    return {"samples": samples, "checks": checks(samples, cfg),
            "scene_ids": [e.scene_id for e in episodes],
            "total_seconds": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    p = argparse.ArgumentParser(prog="python -m experiments.soak",
                                description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_dataclass_args(p, SoakConfig())
    p.add_argument("--replot", action="store_true",
                   help="only redraw soak.png from the soak.json in --out")
    a = p.parse_args(argv)
    cfg = config_from_args(SoakConfig, a)
    out = Path(cfg.out)
    if a.replot:
        saved = json.loads((out / "soak.json").read_text())
        print(f"wrote {plot(saved['samples'], SoakConfig(**saved['config']), out / 'soak.png')}")
        return 0
    result = run(cfg)
    write_json(out / "soak.json", {**result, **provenance(asdict(cfg))})
    plot(result["samples"], cfg, out / "soak.png")
    failed = [k for k, c in result["checks"].items() if not c["ok"]]
    for k, c in result["checks"].items():
        print(f"{'ok  ' if c['ok'] else 'FAIL'} {k}: {c['value']:.3g} (limit {c['limit']})")
    print(f"wrote {out / 'soak.json'} and {out / 'soak.png'} "
          f"({result['total_seconds'] / 60:.1f} min)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
