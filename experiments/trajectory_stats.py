"""How the agents of a PointNav run moved, from the paths in its records: where the steps went
when an episode failed.

    python -m experiments.trajectory_stats RUN_DIR [--revisit-radius 0.3] [--revisit-gap 30]

Per agent, over its episodes and over its failed ones: the share that timed out (the step
limit, not STOP), the share of steps spent *revisiting* (the agent stands within
``--revisit-radius`` m of where it stood at least ``--revisit-gap`` steps earlier: loops and
oscillation), the share of steps that moved (forward steps that were not blocked), collisions
per 100 steps, and the path length over the geodesic distance. Writes
``trajectory_stats.json`` and ``.md`` into RUN_DIR. Records made before paths were recorded
are refused with the reason.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from pointnav_env.provenance import provenance, write_atomic, write_json


def revisit_share(path: np.ndarray, radius: float, gap: int) -> float:
    """Share of the positions (N, 2) m within ``radius`` of one at least ``gap`` steps older."""
    if len(path) <= gap:
        return 0.0
    tree = cKDTree(path)
    hits = 0
    for i in range(gap, len(path)):
        near = tree.query_ball_point(path[i], radius)
        hits += any(j <= i - gap for j in near)
    return hits / (len(path) - gap)


def episode_stats(rec: dict[str, Any], radius: float, gap: int) -> dict[str, float]:
    path = np.asarray(rec["path"], float)
    steps = max(int(rec["steps"]), 1)
    moved = np.linalg.norm(np.diff(path, axis=0), axis=1) > 0.05
    return {"success": float(rec["success"]), "timed_out": float(not rec.get("stopped", True)),
            "revisit": revisit_share(path, radius, gap), "moving": float(moved.mean()),
            "collisions_per_100": 100 * float(rec.get("collisions", 0)) / steps,
            "path_over_geodesic": float(rec.get("path_length", 0.0))
            / max(float(rec["geodesic_distance"]), 1e-6)}


def summarise(stats: list[dict[str, float]]) -> dict[str, float]:
    keys = stats[0].keys() if stats else []
    return {"episodes": len(stats), **{k: float(np.mean([s[k] for s in stats])) for k in keys}}


def run_stats(folder: Path, radius: float, gap: int) -> dict[str, dict[str, Any]]:
    """{agent: {"all": ..., "failed": ...}} of a run folder's records."""
    rows = {}
    for f in sorted(folder.glob("episodes_*.jsonl")):
        recs = [json.loads(x) for x in f.read_text().splitlines() if x.strip()]
        recs = [r for r in recs if r.get("error") is None]
        if not recs:
            continue
        if any("path" not in r for r in recs):
            raise ValueError(f"{f} has records without paths (made before paths were "
                             "recorded); rerun that agent to measure its trajectories")
        stats = [episode_stats(r, radius, gap) for r in recs]
        failed = [s for s in stats if s["success"] < 0.5]
        rows[recs[0]["agent"]] = {"all": summarise(stats), "failed": summarise(failed)}
    if not rows:
        raise ValueError(f"no episode records in {folder}")
    return rows


def markdown(rows: dict[str, dict[str, Any]], radius: float, gap: int) -> str:
    cols = ("success", "timed_out", "revisit", "moving", "collisions_per_100",
            "path_over_geodesic")
    lines = [f"# How the agents moved (revisit: within {radius} m of a position at least {gap} "
             "steps older)", "", "| agent | episodes | n | " + " | ".join(cols) + " |",
             "|---|---|---|" + "---|" * len(cols)]
    for agent, by in rows.items():
        for which, s in by.items():
            if s["episodes"]:
                lines.append(f"| {agent} | {which} | {s['episodes']} | "
                             + " | ".join(f"{s[c]:.2f}" for c in cols) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.trajectory_stats",
                                description=__doc__.split("\n")[0])
    p.add_argument("run", type=Path)
    p.add_argument("--revisit-radius", type=float, default=0.3)
    p.add_argument("--revisit-gap", type=int, default=30)
    a = p.parse_args(argv)
    try:
        rows = run_stats(a.run, a.revisit_radius, a.revisit_gap)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    md = markdown(rows, a.revisit_radius, a.revisit_gap)
    write_atomic(a.run / "trajectory_stats.md", md)
    write_json(a.run / "trajectory_stats.json", {"rows": rows, "provenance": provenance(vars(a))})
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
