"""How well the shipped mappers' local maps hold up from one world to another: a quick probe
on frames an agent sees, before the layout dataset exists in every world.

    python -m experiments.transfer_probe [--worlds v1,v2,v2_heldout] [--split train]
        [--houses 6] [--frames 48] [--mapper indolayout --mapper occant --mapper ans]

Frames: each episode start of the split's first ``--houses`` houses (the same seeds in every
world), then a few random actions, until ``--frames``. Per world and mapper: occupied / free
IoU and their mean against the env's amodal local map (``indolayout.metrics``), and the
expected calibration error of the occupied and free probabilities
(``indolayout.calibration``). Writes ``probe.json`` (config, code version, machine),
``probe.md`` and ``probe.png`` (a frame per world: RGB, truth, each mapper) under ``--out``.
This is not Table 6.1 (that needs the layout dataset of each world); it is the same
measurement on fewer, unfiltered frames.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pointnav_env.png import write_figure
from pointnav_env.provenance import provenance, write_atomic, write_json

SENSORS = ("rgb", "depth", "local_map")


@dataclass
class ProbeConfig:
    worlds: tuple[str, ...] = ("v1", "v2", "v2_heldout")
    mappers: tuple[str, ...] = ("indolayout", "occant", "ans")
    split: str = "train"
    houses: int = 6
    frames: int = 48
    steps_between: int = 6
    seed: int = 0
    out: str = "results/transfer_probe"


def world_frames(world: str, cfg: ProbeConfig) -> list[dict[str, np.ndarray]]:
    """``cfg.frames`` observations (rgb, depth, local_map) from the world's split houses."""
    import gymnasium as gym

    import pointnav_env  # noqa: F401

    env = gym.make("IndoPointNav-v0", split=cfg.split, num_scenes=cfg.houses, world=world,
                   sensors=SENSORS, episodes_per_scene=max(1, cfg.frames // cfg.houses // 2),
                   disable_env_checker=True)
    rng = np.random.default_rng(cfg.seed)
    frames: list[dict[str, np.ndarray]] = []
    obs, _ = env.reset(seed=cfg.seed)
    with tqdm(total=cfg.frames, desc=f"{world} frames", dynamic_ncols=True) as bar:
        while len(frames) < cfg.frames:
            frames.append({k: np.array(obs[k]) for k in SENSORS})
            bar.update(1)
            done = False
            for _ in range(cfg.steps_between):
                obs, _, term, trunc, _ = env.step(int(rng.choice([1, 1, 2, 3])))
                if term or trunc:
                    done = True
                    break
            if done or rng.random() < 0.5:
                obs, _ = env.reset()
    env.close()
    return frames


def score(mapper, frames: list[dict[str, np.ndarray]]) -> tuple[dict[str, float], np.ndarray]:
    """Layout IoU and calibration of one mapper on the frames; and its first prediction."""
    from indolayout.calibration import Calibration
    from indolayout.metrics import LayoutMetrics

    metrics, calibration, first = LayoutMetrics(), Calibration(), None
    for f in frames:
        probs = np.asarray(mapper.predict(f), np.float64)[None]
        truth = f["local_map"][None].astype(np.int64)
        pred = probs.argmax(1)
        metrics.update(pred, truth, probs)
        calibration.update(probs, truth)
        first = pred[0] if first is None else first
    m = metrics.compute()
    keep = {k: float(v) for k, v in m.items() if k.startswith(("iou_", "miou"))}
    return {**keep, **calibration.summary()}, first


def run(cfg: ProbeConfig) -> dict:
    from agents.mappers import make_mapper

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    mappers = {m: make_mapper(m) for m in cfg.mappers}
    rows, examples = {}, {}
    for world in cfg.worlds:
        frames = world_frames(world, cfg)
        rows[world], preds = {}, []
        for name, mapper in mappers.items():
            rows[world][name], first = score(mapper, frames)
            preds.append(first)
        examples[world] = (frames[0]["rgb"], frames[0]["local_map"], preds)
    md = markdown(rows, cfg)
    write_atomic(out / "probe.md", md)
    picture(examples, cfg, out / "probe.png")
    result = {"rows": rows, "provenance": provenance(asdict(cfg))}
    write_json(out / "probe.json", result)
    print(md)
    return result


def markdown(rows: dict[str, dict[str, dict[str, float]]], cfg: ProbeConfig) -> str:
    keys = sorted(next(iter(next(iter(rows.values())).values())))
    lines = [f"# Mappers across worlds ({cfg.split} houses, {cfg.frames} frames per world)", "",
             "| world | mapper | " + " | ".join(keys) + " |",
             "|---|---|" + "---|" * len(keys)]
    for world, by_mapper in rows.items():
        for name, r in by_mapper.items():
            lines.append(f"| {world} | {name} | " + " | ".join(f"{r[k]:.3f}" for k in keys) + " |")
    return "\n".join(lines) + "\n"


def picture(examples: dict, cfg: ProbeConfig, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = 2 + len(cfg.mappers)
    fig, axes = plt.subplots(len(examples), cols, figsize=(2.2 * cols, 2.3 * len(examples)),
                             squeeze=False)
    for row, (world, (rgb, truth, preds)) in zip(axes, examples.items(), strict=False):
        row[0].imshow(rgb)
        row[0].set_title(world, fontsize=8)
        for ax, img, title in zip(row[1:], [truth, *preds], ["truth", *cfg.mappers], strict=False):
            ax.imshow(img, cmap="gray", vmin=0, vmax=2, interpolation="nearest")
            ax.set_title(title, fontsize=8)
        for ax in row:
            ax.set_axis_off()
    fig.tight_layout()
    write_figure(fig, path, dpi=80)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    p = argparse.ArgumentParser(prog="python -m experiments.transfer_probe",
                                description=__doc__.split("\n")[0])
    p.add_argument("--worlds", default="v1,v2,v2_heldout")
    p.add_argument("--mapper", action="append", default=None)
    p.add_argument("--split", default="train")
    p.add_argument("--houses", type=int, default=6)
    p.add_argument("--frames", type=int, default=48)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results/transfer_probe")
    a = p.parse_args(argv)
    run(ProbeConfig(worlds=tuple(w.strip() for w in a.worlds.split(",") if w.strip()),
                    mappers=tuple(a.mapper or ProbeConfig.mappers), split=a.split,
                    houses=a.houses, frames=a.frames, seed=a.seed, out=a.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
