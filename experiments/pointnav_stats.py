"""Uncertainty and paired comparisons for PointNav tables.

* :func:`bootstrap_ci`: percentile bootstrap interval of a mean (episodes resampled with
  replacement).
* :func:`mcnemar`: exact McNemar test on paired successes: under the null the discordant
  episodes (one agent succeeds, the other fails) split 50 / 50, so the two-sided p-value is a
  binomial test on them (``scipy.stats.binomtest``).
* :func:`paired_bootstrap`: the mean difference of a paired metric (SPL), its percentile
  interval and a two-sided bootstrap p-value (twice the share of resampled differences on the
  far side of zero), resampling episodes, so both agents keep the same episodes.

Every function is seeded; nothing draws from a global generator.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np
from scipy.stats import binomtest


def bootstrap_ci(values: Sequence[float], level: float = 0.95, n_boot: int = 2000,
                 seed: int = 0) -> tuple[float, float]:
    """(low, high) percentile bootstrap interval of the mean of ``values``; (nan, nan) when
    empty, (v, v) for a constant sample."""
    v = np.asarray(values, float)
    if len(v) == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, len(v), (n_boot, len(v)))].mean(axis=1)
    a = (1.0 - level) / 2.0
    return float(np.quantile(means, a)), float(np.quantile(means, 1.0 - a))


@dataclass(frozen=True)
class McNemar:
    """Paired success counts: ``only_a`` episodes solved by A alone, ``only_b`` by B alone."""

    only_a: int
    only_b: int
    both: int
    neither: int
    p_value: float


def mcnemar(success_a: Sequence[float], success_b: Sequence[float]) -> McNemar:
    """Exact two-sided McNemar test of paired binary outcomes (same episodes, same order)."""
    a = np.asarray(success_a, float) > 0.5
    b = np.asarray(success_b, float) > 0.5
    if a.shape != b.shape:
        raise ValueError(f"paired outcomes need the same episodes, got {a.shape} and {b.shape}")
    only_a, only_b = int((a & ~b).sum()), int((~a & b).sum())
    n = only_a + only_b
    p = 1.0 if n == 0 else float(binomtest(only_a, n, 0.5).pvalue)
    return McNemar(only_a, only_b, int((a & b).sum()), int((~a & ~b).sum()), p)


def paired_bootstrap(x_a: Sequence[float], x_b: Sequence[float], level: float = 0.95,
                     n_boot: int = 2000, seed: int = 0) -> dict[str, float]:
    """Mean of ``x_a - x_b`` over paired episodes, its percentile interval and a two-sided
    bootstrap p-value."""
    d = np.asarray(x_a, float) - np.asarray(x_b, float)
    if len(d) == 0:
        return {"diff": float("nan"), "lo": float("nan"), "hi": float("nan"),
                "p_value": float("nan")}
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, len(d), (n_boot, len(d)))].mean(axis=1)
    a = (1.0 - level) / 2.0
    if np.all(d == 0):
        p = 1.0
    else:
        p = float(min(1.0, 2.0 * min((means <= 0).mean(), (means >= 0).mean())))
    return {"diff": float(d.mean()), "lo": float(np.quantile(means, a)),
            "hi": float(np.quantile(means, 1.0 - a)), "p_value": p}


def paired_comparisons(records: Sequence[dict[str, Any]], agents: Sequence[str],
                       seed: int = 0) -> list[dict[str, Any]]:
    """Rows comparing every pair of ``agents`` on the episodes both have (no errors), overall
    and per difficulty: success A / B, McNemar counts and p-value, SPL difference with its
    interval and paired-bootstrap p-value."""
    by_agent: dict[str, dict[Any, dict[str, Any]]] = {}
    for r in records:
        if r.get("error") is None:
            by_agent.setdefault(r["agent"], {})[r["episode_id"]] = r
    rows = []
    for a, b in combinations([x for x in agents if x in by_agent], 2):
        common = sorted(set(by_agent[a]) & set(by_agent[b]), key=str)
        for diff in ("easy", "medium", "hard", "overall"):
            ids = [i for i in common if diff == "overall" or by_agent[a][i]["difficulty"] == diff]
            if not ids:
                continue
            sa = [by_agent[a][i]["success"] for i in ids]
            sb = [by_agent[b][i]["success"] for i in ids]
            m = mcnemar(sa, sb)
            spl = paired_bootstrap([by_agent[a][i]["spl"] for i in ids],
                                   [by_agent[b][i]["spl"] for i in ids], seed=seed)
            rows.append({"difficulty": diff, "a": a, "b": b, "episodes": len(ids),
                         "success_a": float(np.mean(sa)), "success_b": float(np.mean(sb)),
                         "only_a": m.only_a, "only_b": m.only_b, "mcnemar_p": m.p_value,
                         "spl_diff": spl["diff"], "spl_diff_lo": spl["lo"],
                         "spl_diff_hi": spl["hi"], "spl_p": spl["p_value"]})
    return rows
