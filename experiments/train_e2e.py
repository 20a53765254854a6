"""The end-to-end RL baseline: PPO (Stable-Baselines3) on IndoPointNav-v0 itself, from RGB +
``pointgoal_with_gps_compass``, with a small CNN (SB3's NatureCNN) and vectorised envs.

    python -m experiments.train_e2e --minutes 20 --image-size 64 --ship

The policy picks forward / left / right and STOP comes from the navigator's rule (goal sensor
under 0.15 m; :mod:`agents.e2e` says why); ``--stop-action policy`` learns STOP as a fourth
action instead.

Trains within a stated wall-clock budget (``--minutes``, over all runs of the output folder:
a resumed run only uses what is left; or ``--timesteps``), shows a progress bar with the running
success rate, logs to TensorBoard (``<out>/tb``), checkpoints to ``<out>/last.zip`` with the
training clock in ``<out>/clock.json`` (rerunning resumes), and ``--ship`` copies the policy to
``agents/weights/e2e_ppo.zip`` with its config. Evaluate it with the modular agents:
``python -m experiments.pointnav --agent ppo --mapper oracle``. This row shows what
end-to-end RL gets for that compute; it is not a tuned result.
"""

from __future__ import annotations

import argparse
import functools
import os
import shutil
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

from experiments.cli import add_dataclass_args, config_from_args
from experiments.ppo_common import TrainingClock, progress_callback, timing
from pointnav_env.provenance import provenance, write_json


@dataclass
class E2EConfig:
    minutes: float = 20.0
    timesteps: int = 2_000_000
    n_envs: int = 2
    num_scenes: int = 20
    image_size: int = 128
    # an untrained policy calls STOP every few steps: hundreds of episodes a minute, so stay
    # in a house for many of them (building a house's bundle takes ~1 s)
    episodes_per_scene: int = 200
    stop_action: str = "rule"   # rule: STOP by the navigator's rule (agents.e2e); policy: learned
    seed: int = 0
    lr: float = 2.5e-4
    n_steps: int = 128
    batch_size: int = 128
    n_epochs: int = 4
    out: str = "runs/e2e_ppo"


def make_env(cfg: E2EConfig, rank: int):
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    import pointnav_env  # noqa: F401

    env = gym.make("IndoPointNav-v0", split="train", num_scenes=cfg.num_scenes,
                   image_size=cfg.image_size, balanced=True,
                   episodes_per_scene=cfg.episodes_per_scene,
                   sensors=("rgb", "pointgoal_with_gps_compass"))
    if cfg.stop_action == "rule":
        from agents.e2e import AutoStop

        env = AutoStop(env)
    elif cfg.stop_action != "policy":
        raise ValueError(f"--stop-action must be rule or policy, got {cfg.stop_action!r}")
    env.reset(seed=cfg.seed * 1000 + rank)
    return Monitor(env)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_dataclass_args(p, E2EConfig())
    p.add_argument("--ship", action="store_true", help="copy to agents/weights/e2e_ppo.zip")
    a = p.parse_args(argv)
    cfg = config_from_args(E2EConfig, a)
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [functools.partial(make_env, cfg, r) for r in range(cfg.n_envs)]
    env = SubprocVecEnv(fns, start_method="spawn") if cfg.n_envs > 1 else DummyVecEnv(fns)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    if (out / "last.zip").exists():
        model = PPO.load(out / "last.zip", env=env, device="cpu")
    else:
        model = PPO("MultiInputPolicy", env, learning_rate=cfg.lr, n_steps=cfg.n_steps,
                    batch_size=cfg.batch_size, n_epochs=cfg.n_epochs, seed=cfg.seed,
                    device="cpu", tensorboard_log=str(out / "tb"), verbose=0)
    start, clock = model.num_timesteps, TrainingClock(out)
    if start < cfg.timesteps and clock.total < 60 * cfg.minutes:  # budget over all runs
        clock.start()
        model.learn(cfg.timesteps - start, reset_num_timesteps=False, tb_log_name="ppo",
                    callback=progress_callback(cfg.timesteps, start, 10_000, out, clock,
                                               desc="PPO end-to-end",
                                               max_seconds=60 * cfg.minutes))
        model.save(out / "last.zip")
        clock.stop(model.num_timesteps)
    if not (out / "last.zip").exists():  # nothing trained (a zero budget): save the initial one
        model.save(out / "last.zip")
    env.close()
    summary = {"timesteps": int(model.num_timesteps), **timing(clock, model.num_timesteps),
               **provenance(asdict(cfg))}
    write_json(out / "summary.json", summary)
    print(f"trained {summary['timesteps']} steps in {summary['train_seconds'] / 60:.1f} min "
          f"({summary['steps_per_second']} steps/s)")
    if a.ship:
        from agents.learned_policy import WEIGHTS

        WEIGHTS.mkdir(parents=True, exist_ok=True)
        shutil.copy(out / "last.zip", WEIGHTS / "e2e_ppo.zip")
        write_json(WEIGHTS / "e2e_ppo.json", {
            **summary,
            "command": "python -m experiments.train_e2e " + " ".join(argv or sys.argv[1:])})
    return 0


if __name__ == "__main__":
    sys.exit(main())
