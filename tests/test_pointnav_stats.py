"""PointNav statistics against hand-computed values and scipy's own tests."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import binom

from experiments.pointnav_stats import bootstrap_ci, mcnemar, paired_bootstrap, paired_comparisons


def test_mcnemar_counts_and_exact_p_value() -> None:
    a = [1, 1, 1, 1, 1, 1, 0, 0, 1, 0]
    b = [0, 0, 0, 0, 0, 1, 1, 0, 1, 0]
    m = mcnemar(a, b)
    assert (m.only_a, m.only_b, m.both, m.neither) == (5, 1, 2, 2)
    # two-sided exact: 2 * P(X <= 1), X ~ Bin(6, 0.5) = 2 * 7 / 64
    assert m.p_value == pytest.approx(2 * binom.cdf(1, 6, 0.5)) == pytest.approx(14 / 64)
    assert mcnemar([1, 0], [1, 0]).p_value == 1.0
    with pytest.raises(ValueError, match="same episodes"):
        mcnemar([1, 0], [1])


def test_bootstrap_interval_covers_the_mean_and_shrinks_with_n() -> None:
    rng = np.random.default_rng(1)
    small, large = rng.random(20), rng.random(2000)
    lo_s, hi_s = bootstrap_ci(small)
    lo_l, hi_l = bootstrap_ci(large)
    assert lo_s < small.mean() < hi_s and lo_l < large.mean() < hi_l
    assert hi_l - lo_l < (hi_s - lo_s) / 5  # ~ 1 / sqrt(n): 10x the width
    # the normal approximation of the mean of 2000 uniforms: half-width 1.96 * sd / sqrt(n)
    assert (hi_l - lo_l) / 2 == pytest.approx(1.96 * large.std() / math.sqrt(2000), rel=0.1)
    assert bootstrap_ci([1.0, 1.0, 1.0]) == (1.0, 1.0)
    assert all(math.isnan(v) for v in bootstrap_ci([]))


def test_paired_bootstrap_sees_a_consistent_difference() -> None:
    rng = np.random.default_rng(2)
    base = rng.random(60)
    better = base + 0.1 + 0.01 * rng.standard_normal(60)
    r = paired_bootstrap(better, base)
    assert r["diff"] == pytest.approx(0.1, abs=0.01) and r["lo"] > 0.09 and r["p_value"] == 0.0
    same = paired_bootstrap(base, base)
    assert same["diff"] == 0.0 and same["p_value"] == 1.0
    noise = paired_bootstrap(base, rng.permutation(base))
    assert noise["lo"] < 0 < noise["hi"] and noise["p_value"] > 0.05


def test_paired_comparisons_use_only_common_episodes() -> None:
    recs = []
    for i in range(4):
        recs.append({"agent": "x", "episode_id": i, "difficulty": "easy", "success": 1.0,
                     "spl": 0.8, "error": None})
        recs.append({"agent": "y", "episode_id": i, "difficulty": "easy",
                     "success": float(i < 2), "spl": 0.4 * (i < 2), "error": None})
    recs.append({"agent": "y", "episode_id": 9, "difficulty": "easy", "success": 1.0, "spl": 1.0,
                 "error": None})  # x has no episode 9
    rows = paired_comparisons(recs, ["x", "y"])
    easy = next(r for r in rows if r["difficulty"] == "easy")
    assert easy["episodes"] == 4 and (easy["only_a"], easy["only_b"]) == (2, 0)
    assert easy["success_b"] == 0.5 and easy["spl_diff"] == pytest.approx(0.6)
    assert {r["difficulty"] for r in rows} == {"easy", "overall"}


def test_cpu_model_reads_the_flags_that_matter(tmp_path) -> None:
    from pointnav_env.provenance import cpu_model

    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: Test CPU 9000\nflags\t\t: fpu avx2 avx512f "
                    "amx_bf16 sse\n\nprocessor\t: 1\nmodel name\t: Test CPU 9000\n")
    assert cpu_model(str(info)) == {"cpu_model": "Test CPU 9000",
                                    "cpu_flags": ["avx2", "avx512f", "amx_bf16"]}
    assert cpu_model(str(tmp_path / "missing")) == {}
