"""Train the learned local policy: PPO (Stable-Baselines3) on the render-free IndoWaypoint-v0.

    python -m experiments.train_local_policy --timesteps 1000000 --noise 1.0 --ship

Vectorised envs in one process (the env is render-free: thousands of steps/s per core),
TensorBoard logs in ``<out>/tb``, a checkpoint every ``--save-every`` steps (rerunning the
command resumes from ``<out>/last.zip``), then an evaluation on ``--eval-episodes`` episodes of
the val houses (waypoint success rate). ``--ship`` copies the policy to
``agents/weights/local_policy.zip`` with ``local_policy.json`` (command, config, evaluation,
code version).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.cli import add_dataclass_args, config_from_args
from experiments.ppo_common import TrainingClock, progress_callback, timing
from pointnav_env.provenance import provenance, write_json


@dataclass
class LocalPolicyConfig:
    timesteps: int = 1_000_000
    n_envs: int = 8
    num_scenes: int = 20
    noise: float = 1.0
    seed: int = 0
    lr: float = 3e-4
    n_steps: int = 256
    batch_size: int = 512
    n_epochs: int = 4
    gamma: float = 0.98
    ent_coef: float = 0.01
    save_every: int = 100_000
    eval_episodes: int = 500
    out: str = "runs/local_policy"


def make_vec_env(cfg: LocalPolicyConfig, split: str, n_envs: int, seed: int):
    """``n_envs`` waypoint envs sharing one set of navmaps, in a DummyVecEnv."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from pointnav_env.waypoint_env import WaypointEnv

    first = WaypointEnv(split, cfg.num_scenes, actuation_noise=cfg.noise)
    envs = [first] + [WaypointEnv(navmaps=first.navmaps, actuation_noise=cfg.noise)
                      for _ in range(n_envs - 1)]
    vec = DummyVecEnv([(lambda e=e: Monitor(e)) for e in envs])
    vec.seed(seed)
    return vec


def evaluate_policy(choose: Callable[[dict[str, np.ndarray]], int], cfg: LocalPolicyConfig,
                    episodes: int, seed: int = 1) -> dict[str, float]:
    """Waypoint success rate, mean steps and collisions on val houses of the policy
    ``choose(observation) -> waypoint action``; the episodes depend only on ``seed``."""
    from pointnav_env.waypoint_env import WaypointEnv

    env = WaypointEnv("val", min(cfg.num_scenes, 10), actuation_noise=cfg.noise)
    succ, steps, hits = [], [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed * 100_000 + k)
        done = False
        n = c = 0
        while not done:
            obs, _, term, trunc, info = env.step(int(choose(obs)))
            done, n, c = term or trunc, n + 1, c + info["collided"]
        succ.append(float(info["success"]))
        steps.append(n)
        hits.append(c)
    return {"episodes": episodes, "success": float(np.mean(succ)),
            "steps": float(np.mean(steps)), "collisions": float(np.mean(hits))}


def heuristic_choice(obs: dict[str, np.ndarray]) -> int:
    """The navigator's heuristic local policy (:class:`agents.local_policy.HeuristicLocalPolicy`)
    on a waypoint observation, as a waypoint action: the goal is placed in the agent's frame
    from its distance and bearing."""
    from agents.local_policy import HeuristicLocalPolicy
    from pointnav_env.waypoint_env import TO_POINTNAV

    dist, cos_b, sin_b = (float(v) for v in obs["goal"])
    action = HeuristicLocalPolicy().act(np.zeros(3), np.array([dist * cos_b, dist * sin_b]), {})
    return TO_POINTNAV.index(action)


def train_local_policy(cfg: LocalPolicyConfig) -> dict[str, Any]:
    from stable_baselines3 import PPO

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    env = make_vec_env(cfg, "train", cfg.n_envs, cfg.seed)
    if (out / "last.zip").exists():
        model = PPO.load(out / "last.zip", env=env, device="cpu")
        print(f"resuming {out / 'last.zip'} at {model.num_timesteps} steps")
    else:
        model = PPO("MultiInputPolicy", env, learning_rate=cfg.lr, n_steps=cfg.n_steps,
                    batch_size=cfg.batch_size, n_epochs=cfg.n_epochs, gamma=cfg.gamma,
                    ent_coef=cfg.ent_coef, seed=cfg.seed, device="cpu", verbose=0,
                    tensorboard_log=str(out / "tb"),
                    policy_kwargs={"net_arch": [128, 128]})
    start, clock = model.num_timesteps, TrainingClock(out)
    left = cfg.timesteps - start
    if left > 0:
        clock.start()
        model.learn(left, callback=progress_callback(cfg.timesteps, start, cfg.save_every, out,
                                                     clock, desc="PPO local policy"),
                    reset_num_timesteps=False, tb_log_name="ppo")
        model.save(out / "last.zip")
        clock.stop(model.num_timesteps)
    evaluation = evaluate_policy(lambda o: int(model.predict(o, deterministic=True)[0]), cfg,
                                 cfg.eval_episodes)
    heuristic = evaluate_policy(heuristic_choice, cfg, cfg.eval_episodes)
    summary = {"timesteps": int(model.num_timesteps),
               **timing(clock, model.num_timesteps),
               "eval_val": evaluation, "eval_val_heuristic": heuristic, **provenance(asdict(cfg))}
    write_json(out / "summary.json", summary)
    return summary


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_dataclass_args(p, LocalPolicyConfig())
    p.add_argument("--ship", action="store_true", help="copy to agents/weights/local_policy.zip")
    a = p.parse_args(argv)
    cfg = config_from_args(LocalPolicyConfig, a)
    summary = train_local_policy(cfg)
    print(f"waypoint success on val: {summary['eval_val']['success']:.3f} (heuristic "
          f"{summary['eval_val_heuristic']['success']:.3f}) "
          f"({summary['timesteps']} steps, {summary['steps_per_second']} steps/s)")
    if a.ship:
        from agents.learned_policy import WEIGHTS

        WEIGHTS.mkdir(parents=True, exist_ok=True)
        shutil.copy(Path(cfg.out) / "last.zip", WEIGHTS / "local_policy.zip")
        write_json(WEIGHTS / "local_policy.json", {
            **summary,
            "command": "python -m experiments.train_local_policy "
                       + " ".join(argv or sys.argv[1:])})
        print(f"shipped {WEIGHTS / 'local_policy.zip'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
