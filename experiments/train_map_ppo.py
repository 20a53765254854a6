"""PPO over the agent's own map (issue 35): Stable-Baselines3 on the render-free
``IndoMapNav-v0``, train houses, resumable across runs and machines.

    python -m experiments.train_map_ppo --timesteps 2000000 --minutes 60 [--map-errors mix]
        [--out runs/map_ppo] [--ship]

The policy (:class:`agents.map_policy.MapFeatures` + SB3's MLPs) sees both map crops, the goal
and the previous action, and picks forward / left / right; STOP comes from the navigator's rule
(goal under 0.15 m, :class:`agents.e2e.AutoStop`), as for every agent of the tables. The
reward is the task's (progress in geodesic distance, -0.01 a step, +2.5 on success).
``--map-errors`` picks the maps it trains on: ``none`` (the oracle's), a mapper name (its
fitted error model, :mod:`agents.map_errors`), or ``mix`` (the envs cycle through none,
indolayout, occant and ans, one each).

``--n-envs`` envs step in this process (a DummyVecEnv: one core; the env is render-free, so
batching the policy over envs is what pays). Trains until ``--timesteps`` (over all runs) or
the wall-clock ``--minutes`` of this run; progress bar with the running success rate;
TensorBoard under ``<out>/tb``; ``<out>/last.zip`` and ``<out>/clock.json`` every
``--save-every`` steps (rerunning resumes); ``<out>/summary.json`` at the end. ``--ship``
writes the policy alone (no optimiser state: 1.1 MB, small enough to commit) to
``agents/weights/map_ppo.pt`` with its config and clock; on a fresh machine
``--resume-from-shipped`` continues from it (Adam's moments restart). ``--init-from`` starts a
new run from a policy file's weights (step count 0): the imitation-trained policy of
``experiments.train_map_imitation``, which PPO then fine-tunes.
"""

from __future__ import annotations

import argparse
import functools
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

from agents.map_ppo import SHIPPED_MAP_PPO
from experiments.cli import add_dataclass_args, config_from_args
from experiments.ppo_common import TrainingClock, progress_callback, timing
from pointnav_env.provenance import provenance, write_json

ERROR_CYCLE = ("none", "indolayout", "occant", "ans")
SHIPPED = SHIPPED_MAP_PPO  # the agent's file (a module name, so tests can point it elsewhere)


@dataclass
class MapPPOConfig:
    timesteps: int = 2_000_000
    minutes: float = 60.0
    n_envs: int = 8
    num_scenes: int = 60
    episodes_per_scene: int = 20
    map_errors: str = "none"          # none | indolayout | occant | ans | mix
    seed: int = 0
    lr: float = 2.5e-4
    n_steps: int = 256
    batch_size: int = 256
    n_epochs: int = 4
    gamma: float = 0.99
    ent_coef: float = 0.01
    threads: int = 1
    save_every: int = 50_000
    out: str = "runs/map_ppo"
    goal_field: bool = False          # the goal-distance channel (agents.goal_field)
    init_from: str = ""               # a policy .pt (e.g. train_map_imitation's) to start from


def env_errors(cfg: MapPPOConfig, rank: int) -> str | None:
    """The error model of env ``rank`` (None: the clean map)."""
    name = ERROR_CYCLE[rank % len(ERROR_CYCLE)] if cfg.map_errors == "mix" else cfg.map_errors
    if name not in ERROR_CYCLE:
        raise ValueError(f"--map-errors must be one of {', '.join(ERROR_CYCLE)} or mix, got "
                         f"{cfg.map_errors!r}")
    return None if name == "none" else name


def make_env(cfg: MapPPOConfig, rank: int):
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    import agents  # noqa: F401  (registers IndoMapNav-v0)
    from agents.e2e import AutoStop

    env = gym.make("IndoMapNav-v0", split="train", num_scenes=cfg.num_scenes, balanced=True,
                   episodes_per_scene=cfg.episodes_per_scene,
                   map_errors=env_errors(cfg, rank), goal_field=cfg.goal_field,
                   disable_env_checker=True)
    env = AutoStop(env, goal_key="goal")
    env.reset(seed=cfg.seed * 1000 + rank)
    return Monitor(env)


def build_model(cfg: MapPPOConfig, env, resume: Path | None):
    """A new PPO, or the checkpoint ``resume`` (an SB3 ``.zip``; or a shipped policy ``.pt``,
    whose weights and step count a new PPO takes over)."""
    from stable_baselines3 import PPO

    if resume is not None and resume.suffix == ".zip":
        return PPO.load(resume, env=env, device="cpu")
    model = _new_model(cfg, env)
    if resume is None and cfg.init_from:
        model.policy.load_state_dict(load_policy_weights(Path(cfg.init_from)))
    if resume is not None:
        import json

        model.policy.load_state_dict(load_policy_weights(resume))
        info = json.loads(resume.with_suffix(".json").read_text())
        model.num_timesteps = int(info["timesteps"])
        write_json(Path(cfg.out) / "clock.json", {"seconds": info["train_seconds"],
                                                  "timesteps": info["timesteps"]})
    return model


def load_policy_weights(path: Path) -> dict:
    """The state dict of an SB3 policy file (``policy.save``), with a clear error if it is
    not one."""
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy

    if not path.exists():
        raise FileNotFoundError(f"policy file {path} does not exist")
    try:
        return MultiInputActorCriticPolicy.load(path, device="cpu").state_dict()
    except Exception as e:
        raise ValueError(f"{path} is not an SB3 policy file ({e}); give the policy.pt that "
                         "train_map_imitation or train_map_ppo --ship wrote") from e


def _new_model(cfg: MapPPOConfig, env):
    from stable_baselines3 import PPO

    from agents.map_policy import MapFeatures

    return PPO("MultiInputPolicy", env, learning_rate=cfg.lr, n_steps=cfg.n_steps,
               batch_size=cfg.batch_size, n_epochs=cfg.n_epochs, gamma=cfg.gamma,
               ent_coef=cfg.ent_coef, seed=cfg.seed, device="cpu",
               policy_kwargs={"features_extractor_class": MapFeatures,
                              "net_arch": {"pi": [128, 128], "vf": [128, 128]}},
               tensorboard_log=str(Path(cfg.out) / "tb"), verbose=0)


def train(cfg: MapPPOConfig, resume_from_shipped: bool = False) -> dict:
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(cfg.threads)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    env = DummyVecEnv([functools.partial(make_env, cfg, r) for r in range(cfg.n_envs)])
    resume = out / "last.zip" if (out / "last.zip").exists() else (
        SHIPPED if resume_from_shipped and SHIPPED.exists() else None)
    model = build_model(cfg, env, resume)
    start, clock = model.num_timesteps, TrainingClock(out)
    budget = clock.total + 60 * cfg.minutes  # this run's minutes on top of the runs before
    if start < cfg.timesteps:
        clock.start()
        model.learn(cfg.timesteps - start, reset_num_timesteps=False, tb_log_name="ppo",
                    callback=progress_callback(cfg.timesteps, start, cfg.save_every, out, clock,
                                               desc="map PPO", max_seconds=budget))
        model.save(out / "last.zip")
        clock.stop(model.num_timesteps)
    env.close()
    summary = {"timesteps": int(model.num_timesteps), **timing(clock, model.num_timesteps),
               "resumed_from": str(resume) if resume else None, **provenance(asdict(cfg))}
    write_json(out / "summary.json", summary)
    print(f"trained {summary['timesteps']} steps in {summary['train_seconds'] / 60:.1f} min "
          f"({summary['steps_per_second']} steps/s)")
    return summary


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.train_map_ppo",
                                description=__doc__.split("\n")[0])
    add_dataclass_args(p, MapPPOConfig())
    p.add_argument("--resume-from-shipped", action="store_true",
                   help="start from agents/weights/map_ppo.zip when --out has no checkpoint")
    p.add_argument("--ship", action="store_true", help="copy to agents/weights/map_ppo.zip")
    a = p.parse_args(argv)
    cfg = config_from_args(MapPPOConfig, a)
    env_errors(cfg, 0)  # a bad --map-errors fails before any env is built
    summary = train(cfg, a.resume_from_shipped)
    if a.ship:
        SHIPPED.parent.mkdir(parents=True, exist_ok=True)
        from stable_baselines3 import PPO

        PPO.load(Path(cfg.out) / "last.zip", device="cpu").policy.save(SHIPPED)
        write_json(SHIPPED.with_suffix(".json"), {
            **summary,
            "command": "python -m experiments.train_map_ppo " + " ".join(argv or sys.argv[1:])})
    return 0


if __name__ == "__main__":
    sys.exit(main())
