"""PointNav records -> table rows: success and SPL per (difficulty, agent) with bootstrap
intervals, time, collisions, the mapper's influence on the plans, and the agents' labels."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from agents.mappers import MAPPER_REGISTRY
from experiments.agent_names import FOLLOWER, PPO_AGENT, parse_agent
from experiments.pointnav_stats import bootstrap_ci
from indolayout.precision import cpu_description
from pointnav_env.episode_types import DIFFICULTIES

LABELS = {FOLLOWER: "shortest-path follower", PPO_AGENT: "end-to-end PPO (RGB)",
          **{name: entry.label for name, entry in MAPPER_REGISTRY.items()}}


def read_records(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def label(agent: str) -> str:
    parsed = parse_agent(agent)
    if not parsed.is_navigator:
        return LABELS[agent]
    suffix = ("" if parsed.policy == "heuristic" else " -> map PPO" if parsed.map_ppo
              else f" + {parsed.policy} local policy")
    return LABELS.get(parsed.mapper, parsed.mapper) + suffix


def _median(values: list) -> float:
    v = [x for x in values if x is not None and x == x]
    return float(np.median(v)) if v else float("nan")


def cpu_summary() -> str:
    """The CPU's model name and the flags that decide the precision, e.g. "Intel(R) Xeon(R)
    Processor, avx512f avx512_bf16 amx_bf16"."""
    d = cpu_description()
    have = [f for f in ("avx512f", "avx512_bf16", "amx_bf16") if f in d.get("flags", "").split()]
    return f"{d.get('model_name', 'unknown CPU')}, {' '.join(have) or 'no avx512'}"


def mapper_influence(records: list[dict[str, Any]]) -> dict[str, float]:
    """How much the mapper steered: the share of plans whose local goal its map changed
    (against planning on the collision marks alone) and its share of the obstacle cells in
    the planning windows; NaN for agents without a navigator."""
    plans = sum(r.get("plans", 0) for r in records)
    mapper = sum(r.get("mapper_cells", 0) for r in records)
    marks = sum(r.get("collision_cells", 0) for r in records)
    return {"plans": plans,
            "mapper_changed": sum(r.get("mapper_changed_plans", 0) for r in records) / plans
            if plans else float("nan"),
            "mapper_cell_share": mapper / (mapper + marks) if mapper + marks else float("nan")}


def summarize(records: list[dict[str, Any]], seed: int = 0) -> list[dict[str, Any]]:
    """Rows (difficulty, agent) with success and SPL (with 95 % bootstrap intervals),
    SoftSPL, time, collisions and counts."""
    groups: dict[tuple[str, str], list] = defaultdict(list)
    for r in records:
        groups[(r["difficulty"], r["agent"])].append(r)
        groups[("overall", r["agent"])].append(r)
    rows = []
    agents = list(dict.fromkeys(r["agent"] for r in records))
    for diff in (*DIFFICULTIES, "overall"):
        for agent in agents:
            g = groups.get((diff, agent), [])
            if not g:
                continue
            ok = [r for r in g if r.get("error") is None]
            success, spl = [r["success"] for r in g], [r["spl"] for r in g]
            s_lo, s_hi = bootstrap_ci(success, seed=seed)
            p_lo, p_hi = bootstrap_ci(spl, seed=seed)
            rows.append({"difficulty": diff, "agent": label(agent), "key": agent,
                         "success": float(np.mean(success)), "success_lo": s_lo,
                         "success_hi": s_hi,
                         "spl": float(np.mean(spl)), "spl_lo": p_lo, "spl_hi": p_hi,
                         "soft_spl": float(np.mean([r["soft_spl"] for r in g])),
                         "time": float(np.mean([r["steps"] for r in ok])) if ok else float("nan"),
                         "collisions": float(np.mean([r.get("collisions", 0) for r in ok]))
                         if ok else float("nan"),
                         "episodes": len(g), "errors": len(g) - len(ok),
                         "agent_ms": _median([r.get("agent_ms_median") for r in ok]),
                         **mapper_influence(ok),
                         "mapper_ms": _median([r.get("mapper_ms_median") for r in ok])})
    return rows
