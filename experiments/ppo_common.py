"""What the two PPO commands (``train_local_policy``, ``train_e2e``) share: a training clock
that survives interruptions, and the progress / checkpoint / budget callback."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pointnav_env.provenance import write_json


class TrainingClock:
    """Training wall-clock seconds summed over every run of one output folder, kept in
    ``out/clock.json`` and saved together with each checkpoint (so an interrupted and resumed
    run neither loses nor double-counts time, and a wall-clock budget covers all runs)."""

    def __init__(self, out: Path) -> None:
        self.path = Path(out) / "clock.json"
        summary = Path(out) / "summary.json"  # folders trained before the clock existed
        if self.path.exists():
            self.before = float(json.loads(self.path.read_text())["seconds"])
        elif summary.exists():
            self.before = float(json.loads(summary.read_text()).get("train_seconds", 0.0))
        else:
            self.before = 0.0
        self._t0: float | None = None
        self.run_seconds = 0.0          # this run's training seconds, once stopped

    def start(self) -> None:
        self._t0 = time.perf_counter()

    @property
    def total(self) -> float:
        """Seconds so far, all runs included."""
        running = 0.0 if self._t0 is None else time.perf_counter() - self._t0
        return self.before + self.run_seconds + running

    def save(self, timesteps: int) -> None:
        write_json(self.path, {"seconds": round(self.total, 1), "timesteps": int(timesteps)})

    def stop(self, timesteps: int) -> None:
        if self._t0 is not None:
            self.run_seconds += time.perf_counter() - self._t0
            self._t0 = None
        self.save(timesteps)


def progress_callback(total: int, start: int, save_every: int, out: Path, clock: TrainingClock,
                      desc: str = "PPO", max_seconds: float | None = None):
    """An SB3 callback: a tqdm bar with the running success rate (of the last 500 episodes),
    a checkpoint ``out/last.zip`` (with the clock) every ``save_every`` steps, and an optional
    wall-clock budget ``max_seconds`` over all runs (``clock.total``) that ends training."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _Progress(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total, initial=start, desc=desc, dynamic_ncols=True,
                            mininterval=1.0)
            self.succ: list[float] = []
            self.next_save = start + save_every

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            for info, done in zip(self.locals["infos"], self.locals["dones"], strict=False):
                if done:
                    self.succ = (self.succ + [float(info.get("success", False))])[-500:]
            if self.succ:
                self.bar.set_postfix(success=f"{np.mean(self.succ):.3f}")
            if self.num_timesteps >= self.next_save:
                self.model.save(out / "last.zip")
                clock.save(self.num_timesteps)
                self.next_save += save_every
            return max_seconds is None or clock.total < max_seconds

        def _on_training_end(self) -> None:
            self.bar.close()

    return _Progress()


def timing(clock: TrainingClock, timesteps: int) -> dict[str, float]:
    """``train_seconds`` and ``steps_per_second`` over all runs (``timesteps``: the model's
    total, PPO updates included in the time)."""
    rate = timesteps / clock.total if clock.total > 0 else 0.0
    return {"train_seconds": round(clock.total, 1), "steps_per_second": round(rate, 1)}
