"""A self-contained HTML report of PointNav runs: the Table 6.3 table with intervals and
paired tests, success and SPL by difficulty as a chart, and a sortable, filterable table of
every episode whose rows open the episode's top-down map with each agent's trajectory,
start, goal and collisions drawn over it. Inline CSS, script and images: it opens offline.

    python -m experiments.report_html RUN_DIR [RUN_DIR ...] [--out FILE]

One run: writes ``RUN_DIR/report.html`` (``experiments.pointnav`` does this after every
run). Several runs that share episodes: one page comparing them (agents named
``<run>/<agent>``), at ``--out`` (default: ``report.html`` in the first run's folder).
Reads each run's ``pointnav.json``, ``episodes_<agent>.jsonl`` and ``maps/``
(:mod:`experiments.report_maps`); records of runs made before paths were recorded show in
the tables but draw no trajectory.
"""

from __future__ import annotations

import argparse
import base64
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments import report_page as pg
from experiments.report_maps import load_scene_maps, map_key
from pointnav_env.provenance import write_atomic

REPORT = "report.html"


@dataclass
class Run:
    """One run folder's results."""

    folder: Path
    summary: dict[str, Any]
    records: dict[str, list[dict[str, Any]]]  # agent key -> records
    maps: dict[str, dict[str, Any]]


def read_run(folder: Path) -> Run:
    """The results of a run folder; a FileNotFoundError naming what is missing."""
    summary_file = folder / "pointnav.json"
    if not summary_file.is_file():
        raise FileNotFoundError(f"{summary_file} not found: {folder} is not a finished "
                                "experiments.pointnav run (run it first, or pass its --out)")
    summary = json.loads(summary_file.read_text())
    records = {}
    for f in sorted(folder.glob("episodes_*.jsonl")):
        lines = [json.loads(line) for line in f.read_text().splitlines() if line.strip()]
        if lines:
            records[lines[0]["agent"]] = lines
    if not records:
        raise FileNotFoundError(f"no episodes_<agent>.jsonl records in {folder}")
    return Run(folder, summary, records, load_scene_maps(folder / "maps"))


def agent_list(runs: list[Run]) -> list[dict[str, str]]:
    """[{key, label, color, run, agent}] over the runs, in the order of their tables."""
    agents = []
    for run in runs:
        labels = {r["key"]: r["agent"] for r in run.summary.get("rows", [])}
        for a in [*labels, *(k for k in run.records if k not in labels)]:
            if a not in run.records:
                continue
            many = len(runs) > 1
            agents.append({"key": f"{run.folder.name}/{a}" if many else a,
                           "label": f"{run.folder.name}: {labels.get(a, a)}" if many
                           else labels.get(a, a), "run": str(run.folder), "agent": a})
    for i, a in enumerate(agents):
        a["color"] = pg.PALETTE[i % len(pg.PALETTE)]
    return agents


def to_image(world: list[list[float]], m: dict[str, Any]) -> list[list[float]]:
    """World points [[x, y], ...] (m) -> map image points [[u, v], ...], to 0.1 px."""
    a = np.asarray(m["world_to_image"], float)
    p = np.asarray(world, float).reshape(-1, 2) @ a[:, :2].T + a[:, 2]
    return np.round(p, 1).tolist()


def agent_entry(rec: dict[str, Any], m: dict[str, Any] | None) -> dict[str, Any]:
    entry = {k: rec.get(k) for k in ("success", "spl", "steps", "collisions", "video")}
    entry["error"] = rec.get("error")
    if m is not None and rec.get("path"):
        path = rec["path"]
        entry["path"] = to_image(path, m)
        hits = [path[i] for i in rec.get("collided_steps", []) if i < len(path)]
        entry["hits"] = to_image(hits, m) if hits else []
    return entry


def episode_entries(runs: list[Run], agents: list[dict[str, str]], maps: dict[str, Any]
                    ) -> list[dict[str, Any]]:
    """One entry per episode (scene, episode id) with every agent's outcome and path."""
    episodes: dict[str, dict[str, Any]] = {}
    run_of = {str(r.folder): r for r in runs}
    for a in agents:
        for rec in run_of[a["run"]].records[a["agent"]]:
            key = f"{rec['scene_id']}|{rec['episode_id']}"
            mk = map_key(rec["scene_id"], rec.get("storey", 0))
            m = maps.get(mk)
            ep = episodes.setdefault(key, {
                "key": key, "id": rec["episode_id"], "scene": rec["scene_id"],
                "difficulty": rec.get("difficulty"), "geodesic": rec.get("geodesic_distance"),
                "map": mk if m else None, "start": None, "goal": None, "agents": {}})
            ep["agents"][a["key"]] = agent_entry(rec, m)
            if m is not None and rec.get("path") and ep["start"] is None:
                ep["start"] = to_image(rec["path"][:1], m)[0]
            if m is not None and rec.get("goal") and ep["goal"] is None:
                ep["goal"] = to_image([rec["goal"]], m)[0]
    return list(episodes.values())


def summary_sections(run: Run, agents: list[dict[str, str]], many: bool) -> list[str]:
    """The run's header, chart, Table 6.3 and paired tests, as HTML."""
    s, name = run.summary, run.folder.name
    mine = [a for a in agents if a["run"] == str(run.folder)]
    rows = [{**r, "key": f"{name}/{r['key']}" if many else r["key"]} for r in s.get("rows", [])]
    machine = s.get("machine", {})
    head = (f"<h2>{pg.esc(name)}</h2><p class='meta'>command: <code>{pg.esc(s.get('command'))}"
            f"</code><br>code version: {pg.esc(s.get('code_version'))}; machine: "
            f"{pg.esc(machine.get('cpu_model', machine.get('processor', '?')))}, "
            f"{pg.esc(machine.get('cpus', '?'))} CPUs</p><details><summary>config</summary>"
            f"<pre>{pg.esc(json.dumps(s.get('config', {}), indent=1))}</pre></details>")
    chart = (pg.legend(mine) + pg.bar_chart(rows, mine, "success")
             + pg.bar_chart(rows, mine, "spl"))
    table = pg.table(["difficulty", "agent", "success [95 % CI]", "SPL [95 % CI]", "SoftSPL",
                      "time (steps)", "collisions", "episodes", "errors"],
                     [[r["difficulty"], r["agent"], r.get("success_ci"), r.get("spl_ci"),
                       _f(r.get("soft_spl")), _f(r.get("time"), 1), _f(r.get("collisions"), 2),
                       r.get("episodes"), r.get("errors")] for r in s.get("rows", [])],
                     f"class='table63' data-run='{pg.esc(name)}'")
    paired = pg.table(["difficulty", "A vs B", "success A", "success B", "only A", "only B",
                       "McNemar p", "SPL A - B [95 % CI]", "bootstrap p"],
                      [[p["difficulty"], p.get("pair"), _f(p["success_a"]), _f(p["success_b"]),
                        p["only_a"], p["only_b"], _f(p["mcnemar_p"], 3), p.get("spl_diff_ci"),
                        _f(p.get("spl_p"), 3)] for p in s.get("paired", [])])
    return [head, "<h3>Success and SPL by difficulty</h3>", chart,
            "<h3>PointNav by difficulty (Table 6.3)</h3>", table,
            *(["<h3>Paired comparisons (same episodes)</h3>", paired] if s.get("paired") else [])]


def _f(v: Any, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    return f"{float(v):.{digits}f}"


def build(folders: list[Path]) -> str:
    """The report page of the runs in ``folders``."""
    runs = [read_run(Path(f)) for f in folders]
    agents = agent_list(runs)
    maps = {k: v for r in runs for k, v in r.maps.items()}
    many = len(runs) > 1
    sections = [x for r in runs for x in summary_sections(r, agents, many)]
    sections += ["<h2>Episodes</h2>", pg.legend(agents), pg.episode_table(agents)]
    data = {"agents": [{k: a[k] for k in ("key", "label", "color")} for a in agents],
            "maps": {k: {"width": m["width"], "height": m["height"],
                         "src": "data:image/png;base64," + base64.b64encode(m["png"]).decode()}
                     for k, m in maps.items()},
            "episodes": episode_entries(runs, agents, maps)}
    title = "PointNav report: " + ", ".join(r.folder.name for r in runs)
    return pg.page(title, sections, data)


def write_report(folders: list[Path], out: Path | None = None) -> Path:
    """Build the page and write it (default: ``report.html`` in the first run's folder)."""
    out = out or Path(folders[0]) / REPORT
    return write_atomic(out, build(folders))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.report_html",
                                description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="experiments.pointnav run folders")
    p.add_argument("--out", type=Path, default=None, help="the page (default: "
                   "RUN_DIR/report.html of the first run)")
    a = p.parse_args(argv)
    try:
        path = write_report(a.runs, a.out)
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
