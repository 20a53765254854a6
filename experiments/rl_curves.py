"""Training curves of the PPO runs from their TensorBoard logs: a PNG and a JSON.

    python -m experiments.rl_curves --run runs/local_policy --run runs/e2e_ppo

For each run: mean episode reward, mean episode length and steps/s (SB3's ``rollout/`` and
``time/`` scalars) against environment steps, one column per run, written to
``results/rl/training_curves.png`` with the values in ``training_curves.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pointnav_env.png import write_figure
from pointnav_env.provenance import provenance, write_json

TAGS = ("rollout/ep_rew_mean", "rollout/ep_len_mean", "time/fps")


def read_scalars(run: str | Path) -> dict[str, list[tuple[int, float]]]:
    """``{tag: [(step, value), ...]}`` over every TensorBoard event file under ``run/tb``,
    in step order (a resumed run writes a second file)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted(Path(run).glob("tb/**/events.out.tfevents.*"))
    if not files:
        raise FileNotFoundError(f"no TensorBoard logs under {Path(run) / 'tb'}; is {run} a "
                                "train_local_policy / train_e2e output folder?")
    out: dict[str, list[tuple[int, float]]] = {t: [] for t in TAGS}
    for f in files:
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in TAGS:
            if tag in acc.Tags()["scalars"]:
                out[tag] += [(int(e.step), float(e.value)) for e in acc.Scalars(tag)]
    return {t: sorted(v) for t, v in out.items()}


def plot(curves: dict[str, dict[str, list[tuple[int, float]]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(TAGS), len(curves), figsize=(4.5 * len(curves), 7),
                             squeeze=False, sharex="col")
    for j, (name, scalars) in enumerate(curves.items()):
        for i, tag in enumerate(TAGS):
            ax = axes[i][j]
            pts = scalars.get(tag, [])
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], lw=1.2)
            ax.set_ylabel(tag.split("/")[1])
            ax.grid(alpha=0.3)
        axes[0][j].set_title(name)
        axes[-1][j].set_xlabel("env steps")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_figure(fig, path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", action="append", required=True, help="a PPO output folder; repeat")
    p.add_argument("--out", default="results/rl/training_curves")
    a = p.parse_args(argv)
    try:
        curves = {Path(r).name: read_scalars(r) for r in a.run}
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(a.out)
    plot(curves, out.with_suffix(".png"))
    write_json(out.with_suffix(".json"), {"provenance": provenance({"runs": a.run}),
                                          "curves": curves})
    print(f"wrote {out.with_suffix('.png')} and {out.with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
