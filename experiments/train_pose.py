"""Train the learned pose estimator (:mod:`agents.learned_pose`) on walks recorded in `train`
houses, and ship it.

    python -m experiments.train_pose --ship

1. **Record** (resumable: one ``.npz`` per walk under ``<out>/walks/``, skipped when it
   exists). Each walk is one episode of ``IndoPointNav-v0`` on the `train` houses with
   LoCoBot actuation noise: the shortest-path follower toward the goal, a random move
   instead in ``random_prob`` of the steps (and instead of STOP), so the walks turn, detour
   and bump into furniture as navigating agents do. Per step: the depth scan
   (:func:`agents.depth_odometry.planar_scan`) and the true pose.
2. **Train.** Pairs of consecutive steps, each with ``draws`` draws of the odometry noise
   (the env's model: the true increment plus Gaussian noise of
   :data:`pointnav_env.noise.ODOMETRY_STD`), half of them mirrored left-right; their
   correlation volumes (:func:`agents.learned_pose.pair_features`) are computed once and
   cached beside the walks. Mean squared error on the correction in noise-std units. The walks of
   the last ``holdout_scenes`` houses (sorted by id) are held
   out: the checkpoint kept is the one with the lowest held-out error (no `val` house is
   seen). Resumable: ``last.pt`` after every epoch.
3. **Ship** (``--ship``): ``agents/weights/pose_net.pt`` and ``pose_net.json`` (command,
   config, code version, held-out errors against the odometry's).

Threads: ``torch.set_num_threads(threads)``; one heavy job at a time on 2 cores.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pointnav_env import se2
from pointnav_env.noise import ODOMETRY_STD
from pointnav_env.provenance import provenance, write_json


@dataclass
class PoseTrainConfig:
    out: str = "runs/pose_net"
    walks: int = 48                 # recorded walks (episodes) on `train` houses
    num_scenes: int = 40            # train houses the walks are drawn from
    steps: int = 499                # per walk (the env truncates at 500)
    random_prob: float = 0.2
    actuation_noise: float = 1.0
    holdout_scenes: int = 4         # the last houses (sorted ids): checkpoint selection
    draws: int = 3                  # odometry-noise draws (and mirrorings) per training pair
    epochs: int = 40
    batch_size: int = 256
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0
    threads: int = 2
    ship: bool = False

    def __post_init__(self) -> None:
        if self.walks < 2 or self.epochs < 1 or self.batch_size < 1 or self.steps < 2:
            raise ValueError(f"walks >= 2, steps >= 2, epochs >= 1 and batch_size >= 1 "
                             f"needed; got {self}")


# --- 1. recording -----------------------------------------------------------------------

def record_walk(env, seed: int, cfg: PoseTrainConfig) -> dict[str, np.ndarray]:
    """One walk: ``points`` (sum N_k, 2) float16 scans concatenated, ``offsets`` (T + 1,),
    ``true`` (T, 3) true poses in the start frame, ``scene`` (the house id)."""
    from agents.depth_odometry import planar_scan
    from pointnav_env.follower import ShortestPathFollower, wandering_action
    from pointnav_env.sensors import episode_start, pose_in_start_frame

    u = env.unwrapped
    obs, _ = env.reset(seed=seed)
    follower, rng = ShortestPathFollower(u), np.random.default_rng([cfg.seed, seed])
    scans, poses = [], []
    for _ in range(cfg.steps):
        a = u.sim.agent
        poses.append(pose_in_start_frame(a.x, a.y, a.yaw, episode_start(u.episode)))
        scans.append(planar_scan(obs["depth"]).astype(np.float16))
        obs, _, terminated, truncated, _ = env.step(
            wandering_action(follower, rng, cfg.random_prob))
        if terminated or truncated:
            break
    offsets = np.cumsum([0] + [len(s) for s in scans])
    return {"points": np.concatenate(scans) if scans else np.zeros((0, 2), np.float16),
            "offsets": offsets, "true": np.asarray(poses, np.float64),
            "scene": np.array(u.episode.scene_id)}


def record(cfg: PoseTrainConfig, walks_dir: Path) -> list[Path]:
    """Record the walks that are not on disk yet; returns every walk's file."""
    import gymnasium as gym
    from tqdm import tqdm

    import pointnav_env  # noqa: F401 - registers the env

    walks_dir.mkdir(parents=True, exist_ok=True)
    paths = [walks_dir / f"walk_{i:04d}.npz" for i in range(cfg.walks)]
    todo = [i for i, p in enumerate(paths) if not p.is_file()]
    if todo:
        env = gym.make("IndoPointNav-v0", split="train", num_scenes=cfg.num_scenes,
                       sensors=("depth", "pose"), actuation_noise=cfg.actuation_noise,
                       catalog="auto")
        for i in tqdm(todo, desc="record walks"):
            walk = record_walk(env, cfg.seed * 100_000 + i, cfg)
            tmp = paths[i].with_suffix(".tmp.npz")
            np.savez_compressed(tmp, **walk)
            tmp.replace(paths[i])
        env.close()
    return paths


# --- 2. training ------------------------------------------------------------------------

@dataclass
class Walks:
    """Scans and true increments of consecutive step pairs."""

    scans: list[np.ndarray]         # per step (N, 2) float32, agent frame
    pairs: np.ndarray               # (P, 2) indices into scans: (previous, current)
    true: np.ndarray                # (P, 3) true increments (forward, left, yaw)


def load_walks(paths: list[Path]) -> Walks:
    """Every consecutive pair of the walks ``paths``."""
    if not paths:
        raise ValueError("no recorded walks; run `python -m experiments.train_pose` to record")
    scans: list[np.ndarray] = []
    pairs, true = [], []
    for p in paths:
        with np.load(p) as z:
            pts, off, poses = z["points"].astype(np.float32), z["offsets"], z["true"]
        base = len(scans)
        scans += [pts[off[k]:off[k + 1]] for k in range(len(off) - 1)]
        for k in range(len(poses) - 1):
            pairs.append((base + k, base + k + 1))
            true.append(se2.relative(poses[k], poses[k + 1]))
    return Walks(scans, np.asarray(pairs, np.int64).reshape(-1, 2),
                 np.asarray(true, np.float64).reshape(-1, 3))


def split_holdout(paths: list[Path], holdout_scenes: int) -> tuple[list[Path], list[Path]]:
    """(training walks, held-out walks): the held-out ones are those of the last
    ``holdout_scenes`` houses by sorted id."""
    scene = {}
    for p in paths:
        with np.load(p) as z:
            scene[p] = str(z["scene"])
    held = set(sorted(set(scene.values()))[-holdout_scenes:]) if holdout_scenes > 0 else set()
    train = [p for p in paths if scene[p] not in held]
    if not train:
        raise ValueError(f"holdout_scenes={holdout_scenes} leaves no training walk; "
                         "record more walks or hold out fewer houses")
    return train, [p for p in paths if scene[p] in held]


def make_features(walks: Walks, idx: np.ndarray, rng: np.random.Generator, cfg_net,
                  mirror: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(features (B, F), targets (B, 3) in noise-std units, odometry increments (B, 3)) for
    pairs ``idx``, with fresh odometry noise (and, for half of them, mirrored left-right)."""
    from agents.learned_pose import RESIDUAL_STD, pair_features

    xs, ys, us = [], [], []
    for j in idx:
        prev, cur = walks.scans[walks.pairs[j, 0]], walks.scans[walks.pairs[j, 1]]
        t = walks.true[j].copy()
        if mirror and rng.random() < 0.5:        # left-right mirror: y -> -y, yaw -> -yaw
            prev, cur = prev * (1.0, -1.0), cur * (1.0, -1.0)
            t[1:] = -t[1:]
        u = t + rng.normal(0.0, 1.0, 3) * np.asarray(ODOMETRY_STD)
        u[2] = se2.wrap_angle(u[2])
        xs.append(pair_features(prev, cur, u, cfg_net))
        ys.append(se2.relative(u, t) / RESIDUAL_STD)
        us.append(u)
    return (np.stack(xs) if xs else np.zeros((0, cfg_net.features), np.float32),
            np.asarray(ys, np.float32).reshape(-1, 3), np.asarray(us).reshape(-1, 3))


def feature_set(walks: Walks, draws: int, seed: int, cfg_net, mirror: bool,
                desc: str) -> dict[str, np.ndarray]:
    """``draws`` noise draws of every pair: {"x", "y", "u", "pair"} (pair: index into
    ``walks.pairs``)."""
    from tqdm import tqdm

    rng = np.random.default_rng(seed)
    parts = {"x": [], "y": [], "u": [], "pair": []}
    idx = np.arange(len(walks.pairs))
    for _ in tqdm(range(draws), desc=desc):
        for s in range(0, len(idx), 2048):
            x, y, u = make_features(walks, idx[s:s + 2048], rng, cfg_net, mirror)
            parts["x"].append(x)
            parts["y"].append(y)
            parts["u"].append(u)
            parts["pair"].append(idx[s:s + 2048])
    return {k: np.concatenate(v) for k, v in parts.items()}


def evaluate(model, held: dict[str, np.ndarray], walks: Walks) -> dict[str, float]:
    """Held-out per-step errors: the network's corrected increment and the raw odometry's,
    against the true one (translation mm, heading deg), on fixed noise draws."""
    import torch

    from agents.learned_pose import RESIDUAL_STD

    model.eval()
    with torch.no_grad():
        pred = model(torch.from_numpy(held["x"])).double().numpy()
    err_t, err_h, odo_t, odo_h = [], [], [], []
    for p, u, j in zip(pred, held["u"], held["pair"], strict=True):
        est, t = se2.compose(u, p * RESIDUAL_STD), walks.true[j]
        err_t.append(math.hypot(*(est[:2] - t[:2])))
        err_h.append(abs(math.degrees(se2.wrap_angle(est[2] - t[2]))))
        odo_t.append(math.hypot(*(u[:2] - t[:2])))
        odo_h.append(abs(math.degrees(se2.wrap_angle(u[2] - t[2]))))
    return {"loss": float(((pred - held["y"]) ** 2).mean()),
            "step_translation_mm": 1000 * float(np.mean(err_t)),
            "step_heading_deg": float(np.mean(err_h)),
            "odometry_step_translation_mm": 1000 * float(np.mean(odo_t)),
            "odometry_step_heading_deg": float(np.mean(odo_h)), "pairs": len(pred)}


def train(cfg: PoseTrainConfig, data: dict[str, np.ndarray], held: dict[str, np.ndarray],
          held_walks: Walks, out: Path) -> dict[str, Any]:
    """Train on precomputed features (resuming from ``last.pt``), keep ``best.pt`` (lowest
    held-out loss); returns the history."""
    import torch

    from agents.learned_pose import PoseNet, load_pose_net, save_pose_net

    torch.manual_seed(cfg.seed)
    model = PoseNet()
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = math.ceil(len(data["x"]) / cfg.batch_size)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, cfg.lr,
                                                total_steps=cfg.epochs * steps_per_epoch,
                                                pct_start=0.1)
    history: list[dict[str, Any]] = []
    start, seconds = 0, 0.0
    last = out / "last.pt"
    if last.is_file():
        blob = torch.load(last, map_location="cpu", weights_only=False)
        model.load_state_dict(blob["model"])
        opt.load_state_dict(blob["opt"])
        sched.load_state_dict(blob["sched"])
        start, history, seconds = blob["epoch"], blob["history"], blob["seconds"]
        print(f"resumed from {last} after epoch {start}")
    x, y = torch.from_numpy(data["x"]), torch.from_numpy(data["y"])
    for epoch in range(start, cfg.epochs):
        t0 = time.perf_counter()
        order = torch.from_numpy(np.random.default_rng([cfg.seed, epoch]).permutation(len(x)))
        model.train()
        total = 0.0
        for b in range(steps_per_epoch):
            sel = order[b * cfg.batch_size:(b + 1) * cfg.batch_size]
            loss = torch.nn.functional.mse_loss(model(x[sel]), y[sel])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item()
        seconds += time.perf_counter() - t0
        metrics = evaluate(model, held, held_walks)
        history.append({"epoch": epoch + 1, "train_loss": total / steps_per_epoch,
                        "seconds": round(seconds, 1), "heldout": metrics})
        print(f"epoch {epoch + 1}: train {total / steps_per_epoch:.3f} held-out "
              f"{metrics['loss']:.3f}, {metrics['step_translation_mm']:.2f} mm "
              f"{metrics['step_heading_deg']:.3f} deg (odometry "
              f"{metrics['odometry_step_translation_mm']:.2f} mm "
              f"{metrics['odometry_step_heading_deg']:.3f} deg)")
        best = min(history, key=lambda h: h["heldout"]["loss"])
        if best["epoch"] == epoch + 1:
            save_pose_net(out / "best.pt", model, {"epoch": epoch + 1, "heldout": metrics,
                                                   "config": asdict(cfg)})
        tmp = last.with_suffix(".tmp")
        torch.save({"model": model.state_dict(), "opt": opt.state_dict(),
                    "sched": sched.state_dict(), "epoch": epoch + 1, "history": history,
                    "seconds": seconds}, tmp)
        tmp.replace(last)
    load_pose_net(out / "best.pt")  # fails loudly if the best checkpoint is unreadable
    return {"history": history, "seconds": seconds}


def cached_features(path: Path, make) -> dict[str, np.ndarray]:
    """Features from ``path`` if present, else ``make()`` saved there (atomically)."""
    if path.is_file():
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    feats = make()
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **feats)
    tmp.replace(path)
    return feats


def main(argv: list[str] | None = None) -> int:
    import torch

    from experiments.cli import add_dataclass_args, config_from_args

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_dataclass_args(p, PoseTrainConfig())
    try:
        cfg = config_from_args(PoseTrainConfig, p.parse_args(argv))
    except ValueError as e:
        p.error(str(e))
    torch.set_num_threads(cfg.threads)
    out = Path(cfg.out)
    paths = record(cfg, out / "walks")
    train_paths, held_paths = split_holdout(paths, cfg.holdout_scenes)
    train_walks, held_walks = load_walks(train_paths), load_walks(held_paths or train_paths[-1:])
    print(f"{len(train_walks.pairs)} training pairs from {len(train_paths)} walks, "
          f"{len(held_walks.pairs)} held-out pairs from {len(held_paths)} walks")
    from agents.learned_pose import PoseNetConfig

    net_cfg = PoseNetConfig()
    tag = f"{cfg.walks}w_{cfg.draws}d_s{cfg.seed}"
    data = cached_features(out / f"features_train_{tag}.npz", lambda: feature_set(
        train_walks, cfg.draws, cfg.seed, net_cfg, mirror=True, desc="training features"))
    held = cached_features(out / f"features_heldout_{tag}.npz", lambda: feature_set(
        held_walks, 1, cfg.seed + 1, net_cfg, mirror=False, desc="held-out features"))
    result = train(cfg, data, held, held_walks, out)
    best = min(result["history"], key=lambda h: h["heldout"]["loss"])
    report = {**provenance(asdict(cfg)), "best_epoch": best["epoch"], "heldout": best["heldout"],
              "train_seconds": round(result["seconds"], 1), "history": result["history"],
              "training_pairs": len(train_walks.pairs), "heldout_walks": len(held_paths)}
    write_json(out / "report.json", report)
    if cfg.ship:
        from agents.learned_pose import WEIGHTS

        WEIGHTS.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out / "best.pt", WEIGHTS)
        write_json(WEIGHTS.with_suffix(".json"), report)
        print(f"shipped {WEIGHTS} ({WEIGHTS.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
