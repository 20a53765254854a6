"""Compare PointNav runs made with the same episodes and seeds (e.g. one pose estimator or
noise setting per run): success, SPL, the agent's median pose error at the end, and exact
McNemar tests against the first run, pairing episodes by (scene, episode id).

    python -m experiments.compare_runs results/pointnav/noise_v4/oracle_exact_odometry \\
        results/pointnav/noise_v4/oracle_depth+submap --out results/pointnav/noise_v4/compare

Each run folder is an ``experiments.pointnav`` ``--out`` folder (``episodes_<agent>.jsonl``);
``--agent`` picks the agent where a run holds several (default: the only non-follower one);
``--agent all`` compares every agent the runs share, one block each (e.g. the same table run
with two inference engines). Each row also gives the episodes whose record (success, steps,
SPL) equals the first run's, and the agent's time in the run (the sum of its episodes'
``wall_seconds``). Writes ``<out>.md`` and ``<out>.json`` (with provenance) when ``--out`` is
given.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from experiments.pointnav_stats import mcnemar
from experiments.pointnav_summary import read_records
from pointnav_env.provenance import provenance, write_json


def run_records(folder: Path, agent: str | None = None) -> dict[tuple[str, str], dict[str, Any]]:
    """{(scene_id, episode_id): record} of one agent in a run folder (errored records
    dropped)."""
    files = sorted(folder.glob("episodes_*.jsonl"))
    if agent is not None:
        files = [p for p in files if p.stem == f"episodes_{agent}"]
    else:
        files = [p for p in files if p.stem != "episodes_follower"]
    if len(files) != 1:
        raise ValueError(f"{folder}: expected one agent's episodes_*.jsonl, found "
                         f"{[p.name for p in files]}; pass --agent")
    return {(r["scene_id"], str(r["episode_id"])): r for r in read_records(files[0])
            if r.get("error") is None}


def compare(folders: list[Path], agent: str | None = None) -> list[dict[str, Any]]:
    """One row per run, on the episodes every run has."""
    runs = [run_records(f, agent) for f in folders]
    keys = sorted(set.intersection(*(set(r) for r in runs)))
    if not keys:
        raise ValueError("the runs share no episode; were they made with the same episodes?")
    base = [runs[0][k]["success"] for k in keys]
    rows = []
    for folder, recs in zip(folders, runs, strict=True):
        succ = [recs[k]["success"] for k in keys]
        spl = [recs[k]["spl"] for k in keys]
        pose = [recs[k].get("agent_pose_error") for k in keys]
        pose = [p for p in pose if p is not None]
        row: dict[str, Any] = {"run": str(folder), "episodes": len(keys),
                               "success": float(np.mean(succ)), "spl": float(np.mean(spl)),
                               "pose_error_median_m": float(np.median(pose)) if pose else None,
                               "identical": sum(_same(recs[k], runs[0][k]) for k in keys),
                               "wall_s": float(sum(recs[k].get("wall_seconds") or 0.0
                                                   for k in keys))}
        for d in ("easy", "medium", "hard"):
            s = [recs[k]["success"] for k in keys if recs[k]["difficulty"] == d]
            row[f"success_{d}"] = float(np.mean(s)) if s else None
        if folder != folders[0]:
            m = mcnemar(succ, base)
            row.update(wins=m.only_a, losses=m.only_b, mcnemar_p=m.p_value,
                       spl_diff=float(np.mean(spl)) - float(np.mean([runs[0][k]["spl"]
                                                                     for k in keys])))
        rows.append(row)
    return rows


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return all(a.get(k) == b.get(k) for k in ("success", "steps", "spl"))


def _f(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def shared_agents(folders: list[Path]) -> list[str]:
    """The agents (``episodes_<agent>.jsonl``) every run folder has, follower included."""
    names = [{p.stem.removeprefix("episodes_") for p in f.glob("episodes_*.jsonl")}
             for f in folders]
    return sorted(set.intersection(*names))


def to_markdown(rows: list[dict[str, Any]]) -> str:
    head = ("| agent | run | episodes | success | easy | medium | hard | SPL | pose error at end "
            "(median m) | won / lost vs first | McNemar p | records equal to first | "
            "agent time (s) |\n" + "| --- " * 13 + "|\n")
    body = ""
    for r in rows:
        wl = f"{r['wins']} / {r['losses']}" if "wins" in r else "-"
        p = f"{r['mcnemar_p']:.3g}" if "mcnemar_p" in r else "-"
        pe = f"{r['pose_error_median_m']:.3f}" if r["pose_error_median_m"] is not None else "-"
        body += (f"| {r.get('agent', '-')} | {Path(r['run']).name} | {r['episodes']} | "
                 f"{r['success']:.2f} | {_f(r['success_easy'])} | {_f(r['success_medium'])} | "
                 f"{_f(r['success_hard'])} | {r['spl']:.2f} | {pe} | {wl} | {p} | "
                 f"{r['identical']} | {r['wall_s']:.0f} |\n")
    return head + body


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.compare_runs",
                                description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="experiments.pointnav --out folders")
    p.add_argument("--agent", default=None)
    p.add_argument("--out", default=None, help="write <out>.md and <out>.json")
    a = p.parse_args(argv)
    missing = [str(r) for r in a.runs if not r.is_dir()]
    if missing:
        p.error(f"no such run folder: {', '.join(missing)}")
    if a.agent == "all":
        rows = [{"agent": name, **row} for name in shared_agents(a.runs)
                for row in compare(a.runs, name)]
    else:
        rows = compare(a.runs, a.agent)
    md = to_markdown(rows)
    print(md)
    if a.out:
        out = Path(a.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.with_suffix(".md").write_text(
            "# Paired PointNav runs\n\n" + md + "\nWon / lost: episodes this run solves and the "
            "first does not, and the reverse (exact McNemar test on them).\n\nProduced by `python "
            "-m experiments.compare_runs "
            + " ".join(str(r) for r in a.runs)
            + (f" --agent {a.agent}" if a.agent else "") + f" --out {a.out}`.\n"
        )
        write_json(
            out.with_suffix(".json"),
            {"rows": rows, **provenance({"runs": [str(r) for r in a.runs]})},
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
