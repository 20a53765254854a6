"""Pose estimators side by side on noisy trajectories: the raw odometry, the scan-to-map
matcher and the depth odometry, on the same steps.

    python -m experiments.bench_pose --split val --trajectories 10 --steps 500 --noise 1

``learned`` corrects each odometry increment with a CNN on the two frames' depth scans
(:mod:`agents.learned_pose`, trained on `train` walks by ``experiments.train_pose``);
``depth+submap`` matches each depth scan against the recent keyframes' scans.
``depth+scan`` predicts each pose with the depth odometry's increment and corrects it by the
scan match; ``depth+depthmap`` matches the depth projection against a map of depth projections
instead of the oracle local map (what a learned-mapper agent can use: it has no oracle map).
Every estimator is :class:`agents.pose_estimation.PoseEstimator`, as the navigator runs it. Each
trajectory walks a house of the split with LoCoBot actuation and odometry noise
(``--noise``): the shortest-path follower toward the episode's goal, a random move instead
in ``--random-prob`` of the steps (and instead of STOP), so the walks turn, detour and
brush furniture as navigating agents do. Every estimator sees the same observations
(``pose``: the noisy odometry; ``local_map``: the oracle local map, for the scan matcher's
map; ``depth``). Reported, per estimator: the error of each step's increment (translation
m, heading deg), the pose error (drift) after 100 and 500 steps (median and mean over
trajectories), and ms per step; a plot of drift against steps. Written to ``--out``
(``bench_pose.json``, ``bench_pose.md``, ``drift.png``) with the command, config and code
version.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.depth_odometry import DepthOdometryConfig
from agents.mappers import one_hot
from agents.pose_estimation import POSE_ESTIMATORS, PoseEstimator
from pointnav_env import se2
from pointnav_env.png import write_figure
from pointnav_env.provenance import provenance, write_json

# the navigator's pose sources, with the raw sensor ("none") named "odometry"
ESTIMATORS = ("odometry",) + tuple(s for s in POSE_ESTIMATORS if s != "none")


@dataclass
class PoseBenchConfig:
    split: str = "val"
    num_scenes: int = 10
    trajectories: int = 10
    steps: int = 499           # the env truncates episodes at 500 steps
    noise: float = 1.0
    random_prob: float = 0.2
    seed: int = 0
    out: str = "results/pose"
    estimators: str = ",".join(ESTIMATORS)  # comma-separated subset
    submap_keyframes: int = 0  # 0: agents.pose_estimation.SUBMAP_KEYFRAMES
    # extra rows with other depth-odometry rules, ';'-separated NAME=ESTIMATOR:KEY=VALUE,...
    # (KEY: a field of agents.depth_odometry.DepthOdometryConfig), e.g.
    # "gate4=depth+submap:gate_sigma=4;kf30=depth+submap:submap_keyframes=30"
    variants: str = ""

    def variant_specs(self) -> dict[str, tuple[str, DepthOdometryConfig]]:
        """Each variant's estimator and depth-odometry rules, by row name."""
        from agents.navigator_config import navigator_config

        out: dict[str, tuple[str, DepthOdometryConfig]] = {}
        for spec in filter(None, (v.strip() for v in self.variants.split(";"))):
            name, _, rest = spec.partition("=")
            source, _, keys = rest.partition(":")
            if not name or source not in ESTIMATORS or source in ("odometry", "learned"):
                raise ValueError(f"variant {spec!r}: write NAME=ESTIMATOR:KEY=VALUE,... with "
                                 "a depth estimator "
                                 f"({', '.join(e for e in ESTIMATORS if e.startswith('depth'))})")
            pairs = dict(kv.split("=", 1) for kv in keys.split(",") if kv)
            base = dict(submap_keyframes=self.submap_keyframes) if self.submap_keyframes else {}
            cfg = navigator_config({f"depth_odometry.{k}": v
                                    for k, v in {**base, **pairs}.items()}).depth_odometry
            out[name] = (source, cfg)
        return out

    def names(self) -> tuple[str, ...]:
        names = tuple(n.strip() for n in self.estimators.split(",") if n.strip())
        unknown = [n for n in names if n not in ESTIMATORS]
        if unknown or not (names or self.variants):
            raise ValueError(f"unknown estimators {unknown}; valid: {', '.join(ESTIMATORS)}")
        return names + tuple(self.variant_specs())


def run_trajectory(env, seed: int, cfg: PoseBenchConfig) -> dict[str, Any]:
    """True and estimated poses (start frame) of one walk, and each estimator's time."""
    from pointnav_env.follower import ShortestPathFollower, wandering_action
    from pointnav_env.sensors import episode_start, pose_in_start_frame

    u = env.unwrapped
    obs, _ = env.reset(seed=seed)
    follower, rng = ShortestPathFollower(u), np.random.default_rng([cfg.seed, seed])
    # the navigator's estimators; the scan sources keep a map of the oracle local maps (what
    # the navigator's map is with the oracle mapper)
    names = cfg.names()
    odometry_cfg = (DepthOdometryConfig(submap_keyframes=cfg.submap_keyframes)
                    if cfg.submap_keyframes else None)
    specs = {name: (name, odometry_cfg if name == "depth+submap" else None)
             for name in names if name != "odometry"}
    specs.update(cfg.variant_specs())
    estimators = {name: PoseEstimator(source, odometry_noise=max(cfg.noise, 1e-3), own_map=True,
                                      depth_odometry=rules)
                  for name, (source, rules) in specs.items()}
    poses: dict[str, list[np.ndarray]] = {k: [] for k in ("true", "odometry", *names)}
    seconds = dict.fromkeys(names, 0.0)
    for _ in range(cfg.steps):
        a = u.sim.agent
        poses["true"].append(pose_in_start_frame(a.x, a.y, a.yaw,
                                                 episode_start(u.episode)).astype(np.float64))
        poses["odometry"].append(np.asarray(obs["pose"], np.float64))
        local = one_hot(obs["local_map"])
        for name, estimator in estimators.items():
            t0 = time.perf_counter()
            poses[name].append(np.array(estimator.update(obs, local), np.float64))
            seconds[name] += time.perf_counter() - t0
        obs, _, terminated, truncated, _ = env.step(
            wandering_action(follower, rng, cfg.random_prob))
        if terminated or truncated:
            break
    return {"poses": {k: np.array(v) for k, v in poses.items()}, "seconds": seconds,
            "episode": u.episode.episode_id, "scene": u.episode.scene_id}


def errors(true: np.ndarray, est: np.ndarray) -> dict[str, np.ndarray]:
    """Per-step pose errors (m, deg) and increment errors (m, deg) of one trajectory."""
    pos = np.hypot(*(est[:, :2] - true[:, :2]).T)
    head = np.degrees(np.abs(se2.wrap_angle(est[:, 2] - true[:, 2])))
    inc_t, inc_h = [], []
    for k in range(1, len(true)):
        d = se2.relative(est[k - 1], est[k]) - se2.relative(true[k - 1], true[k])
        inc_t.append(math.hypot(d[0], d[1]))
        inc_h.append(abs(math.degrees(se2.wrap_angle(d[2]))))
    return {"position": pos, "heading": head, "step_translation": np.array(inc_t),
            "step_heading": np.array(inc_h)}


def summarise(runs: list[dict[str, Any]], cfg: PoseBenchConfig) -> list[dict[str, Any]]:
    rows = []
    for name in cfg.names():
        errs = [errors(r["poses"]["true"], r["poses"][name]) for r in runs]
        steps = sum(len(r["poses"]["true"]) for r in runs)
        row: dict[str, Any] = {
            "estimator": name,
            "step_translation_mm": 1000 * float(np.mean(np.concatenate(
                [e["step_translation"] for e in errs]))),
            "step_heading_deg": float(np.mean(np.concatenate([e["step_heading"] for e in errs]))),
            "ms_per_step": (1000 * sum(r["seconds"].get(name, 0.0) for r in runs) / steps
                            if name != "odometry" else 0.0)}
        for at in (100, 500):
            k = min(at, cfg.steps) - 1
            pos = [e["position"][min(k, len(e["position"]) - 1)] for e in errs]
            head = [e["heading"][min(k, len(e["heading"]) - 1)] for e in errs]
            row[f"drift_{at}_median_m"] = float(np.median(pos))
            row[f"drift_{at}_mean_m"] = float(np.mean(pos))
            row[f"heading_{at}_median_deg"] = float(np.median(head))
        rows.append(row)
    return rows


def plot(runs: list[dict[str, Any]], names: tuple[str, ...], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for name in names:
        errs = [errors(r["poses"]["true"], r["poses"][name]) for r in runs]
        n = min(len(e["position"]) for e in errs)
        for ax, key, unit in ((axes[0], "position", "m"), (axes[1], "heading", "deg")):
            m = np.stack([e[key][:n] for e in errs])
            med, lo, hi = (np.percentile(m, q, axis=0) for q in (50, 25, 75))
            line, = ax.plot(np.arange(n), med, label=name)
            ax.fill_between(np.arange(n), lo, hi, color=line.get_color(), alpha=0.2)
            ax.set_xlabel("step")
            ax.set_ylabel(f"pose error ({unit})")
    axes[0].set_title("position drift (median, 25-75 %)")
    axes[1].set_title("heading drift")
    axes[0].legend()
    fig.tight_layout()
    write_figure(fig, path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    import gymnasium as gym

    import pointnav_env  # noqa: F401 - registers the env
    from experiments.cli import add_dataclass_args, config_from_args
    from experiments.report import write_table

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_dataclass_args(p, PoseBenchConfig())
    cfg = config_from_args(PoseBenchConfig, p.parse_args(argv))
    try:
        cfg.names()
    except ValueError as e:
        p.error(str(e))
    env = gym.make("IndoPointNav-v0", split=cfg.split, num_scenes=cfg.num_scenes,
                   sensors=("depth", "pose", "local_map"), actuation_noise=cfg.noise,
                   odometry_noise=cfg.noise, catalog="auto")
    from tqdm import tqdm

    runs = [run_trajectory(env, cfg.seed * 1000 + i, cfg)
            for i in tqdm(range(cfg.trajectories), desc="trajectories")]
    env.close()
    rows = summarise(runs, cfg)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    plot(runs, cfg.names(), out / "drift.png")
    cols = ["estimator", "step_translation_mm", "step_heading_deg", "drift_100_median_m",
            "drift_100_mean_m", "heading_100_median_deg", "drift_500_median_m",
            "drift_500_mean_m", "heading_500_median_deg", "ms_per_step"]
    write_table(out, "bench_pose", rows, cols, asdict(cfg),
                f"Pose estimators on {cfg.trajectories} noisy '{cfg.split}' trajectories "
                f"(noise {cfg.noise:g})",
                ["estimator", "step err (mm)", "step err (deg)", "drift@100 med (m)",
                 "drift@100 mean (m)", "heading@100 med (deg)", "drift@500 med (m)",
                 "drift@500 mean (m)", "heading@500 med (deg)", "ms/step"],
                notes="Step errors: the estimated increment between consecutive steps against "
                      "the true one. Drift: the pose error after that many steps (a walk "
                      "shorter than 500 steps counts at its last step). Scan: oracle local "
                      "maps matched to the map built so far (agents.pose_correction); depth: "
                      "agents.depth_odometry; depth+scan: the depth odometry's increment "
                      "predicts, the scan match corrects.")
    write_json(out / "trajectories.json", {
        "runs": [{"episode": r["episode"], "scene": r["scene"],
                  "poses": {k: v.round(5).tolist() for k, v in r["poses"].items()}}
                 for r in runs], "provenance": provenance(asdict(cfg))})
    for r in rows:
        print(f"{r['estimator']:12s} step {r['step_translation_mm']:6.2f} mm "
              f"{r['step_heading_deg']:.3f} deg | drift@100 {r['drift_100_median_m']:.3f} m "
              f"@500 {r['drift_500_median_m']:.3f} m ({r['heading_500_median_deg']:.2f} deg) | "
              f"{r['ms_per_step']:.1f} ms")
    print(f"written to {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
