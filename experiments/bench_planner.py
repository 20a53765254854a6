"""Benchmark of :func:`agents.astar.astar` against the C++ A* of ``pyastar2d``.

``python -m experiments.bench_planner [--queries 20] [--repeats 3] [--out
results/bench_planner.json]``

On 961 x 961 grids (the global map's size) - an empty one, a seeded field of obstacle blobs
(~25 % blocked) and the same field with a few long walls with door-sized gaps - random
start/goal pairs in the largest 8-connected free component are solved by both planners in the
same run, alternating, each query ``repeats`` times (the fastest repeat counts). Path lengths
are compared with the optimum from an independent Dijkstra (``scipy.sparse.csgraph``) on the
8-connected graph with our movement model (diagonal sqrt(2), no squeezing between two blocked
cells). pyastar2d charges a diagonal step 1, like a cardinal one, and lets diagonal steps
squeeze between blocked cells, so its paths are shortest in the Chebyshev metric, not in length.

Needs the ``bench`` extra: ``pip install -e .[bench]``.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import asdict, dataclass
from importlib import metadata

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from agents.astar import astar, path_length
from pointnav_env.provenance import provenance, write_json

try:
    import pyastar2d
except ImportError:  # pragma: no cover - depends on the environment
    pyastar2d = None


@dataclass
class PlannerBenchConfig:
    size: int = 961
    queries: int = 20
    repeats: int = 3
    blocked_fraction: float = 0.25
    blob_sigma: float = 6.0  # cells: smoothing of the noise that makes the blobs
    walls: int = 4
    gap_cells: int = 16  # 0.8 m doors at 0.05 m
    seed: int = 0
    out: str = "results/bench_planner.json"


# --- grids and queries ------------------------------------------------------------------------

def blob_field(cfg: PlannerBenchConfig, rng: np.random.Generator) -> np.ndarray:
    """Bool (size, size) traversable: smoothed noise thresholded to ``blocked_fraction``."""
    noise = ndimage.gaussian_filter(rng.standard_normal((cfg.size, cfg.size)), cfg.blob_sigma)
    return noise < np.quantile(noise, 1.0 - cfg.blocked_fraction)


def add_walls(trav: np.ndarray, cfg: PlannerBenchConfig, rng: np.random.Generator) -> np.ndarray:
    """A copy of ``trav`` with ``cfg.walls`` 2-cell-thick straight walls across the grid,
    alternately horizontal and vertical, each with two gaps of ``gap_cells``."""
    out = trav.copy()
    n = cfg.size
    for k in range(cfg.walls):
        at = int(rng.integers(n // 8, n - n // 8))
        line = np.ones(n, dtype=bool)
        for g in rng.integers(0, n - cfg.gap_cells, size=2):
            line[g:g + cfg.gap_cells] = False
        if k % 2 == 0:
            out[at:at + 2, line] = False
        else:
            out[line, at:at + 2] = False
    return out


def random_queries(trav: np.ndarray, n: int, rng: np.random.Generator
                   ) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """``n`` (start, goal) pairs drawn in the largest 8-connected traversable component."""
    labels, _ = ndimage.label(trav, structure=np.ones((3, 3)))
    largest = int(np.argmax(np.bincount(labels.ravel())[1:])) + 1
    cells = np.argwhere(labels == largest)
    picks = cells[rng.integers(0, len(cells), size=(n, 2))]
    return [(tuple(map(int, s)), tuple(map(int, g))) for s, g in picks]


def graph_8(trav: np.ndarray) -> csr_matrix:
    """Our movement model as a sparse graph: an edge into every traversable 8-neighbour,
    cost 1 or sqrt(2), a diagonal one unless both orthogonal cells it passes are blocked."""
    h, w = trav.shape
    pad = np.pad(trav, 1)
    r, c = np.mgrid[:h, :w]
    src, dst, cost = [], [], []
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr == dc == 0:
                continue
            ok = pad[1 + dr:1 + dr + h, 1 + dc:1 + dc + w].copy()
            if dr and dc:
                ok &= pad[1 + dr:1 + dr + h, 1:1 + w] | pad[1:1 + h, 1 + dc:1 + dc + w]
            src.append((r * w + c)[ok])
            dst.append(((r + dr) * w + c + dc)[ok])
            cost.append(np.full(ok.sum(), math.sqrt(2.0) if dr and dc else 1.0))
    return csr_matrix((np.concatenate(cost), (np.concatenate(src), np.concatenate(dst))),
                      shape=(h * w, h * w))


# --- timing -----------------------------------------------------------------------------------

def time_query(fn, repeats: int) -> tuple[float, np.ndarray | None]:
    """Fastest of ``repeats`` calls of ``fn()`` in seconds, and its result."""
    best, out = math.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def bench_grid(name: str, trav: np.ndarray, cfg: PlannerBenchConfig,
               rng: np.random.Generator) -> dict:
    """Time both planners on ``cfg.queries`` random queries of one grid."""
    weights = np.where(trav, 1.0, np.inf).astype(np.float32)
    graph = graph_8(trav)
    rows = []
    for s, g in random_queries(trav, cfg.queries, rng):
        t_ours, p_ours = time_query(lambda s=s, g=g: astar(trav, s, g), cfg.repeats)
        t_ref, p_ref = time_query(
            lambda s=s, g=g: pyastar2d.astar_path(weights, s, g, allow_diagonal=True),
            cfg.repeats)
        best = float(dijkstra(graph, indices=s[0] * trav.shape[1] + s[1])[
            g[0] * trav.shape[1] + g[1]])
        rows.append({"start": s, "goal": g, "optimal_cells": best,
                     "ours_s": t_ours, "ref_s": t_ref,
                     "ours_ratio": path_length(p_ours) / best if best > 0 else 1.0,
                     "ref_ratio": path_length(p_ref) / best if best > 0 else 1.0})
    return summarise(name, trav, rows)


def summarise(name: str, trav: np.ndarray, rows: list[dict]) -> dict:
    """Medians (and 90th percentiles) of one grid's per-query rows."""
    ours = np.array([r["ours_s"] for r in rows])
    ref = np.array([r["ref_s"] for r in rows])
    return {"grid": name, "blocked_fraction": float(1.0 - trav.mean()), "queries": len(rows),
            "ours_median_ms": 1e3 * float(np.median(ours)),
            "ref_median_ms": 1e3 * float(np.median(ref)),
            "ours_p90_ms": 1e3 * float(np.quantile(ours, 0.9)),
            "ref_p90_ms": 1e3 * float(np.quantile(ref, 0.9)),
            "time_ratio_median": float(np.median(ours / ref)),
            "ours_length_ratio_max": max(r["ours_ratio"] for r in rows),
            "ref_length_ratio_median": float(np.median([r["ref_ratio"] for r in rows])),
            "ref_length_ratio_max": max(r["ref_ratio"] for r in rows),
            "rows": rows}


# --- entry point ------------------------------------------------------------------------------

def print_table(results: list[dict]) -> None:
    head = (f"{'grid':<12}{'blocked':>8}{'ours ms':>9}{'C++ ms':>9}{'ours/C++':>9}"
            f"{'ours p90':>9}{'C++ p90':>9}{'len ours':>9}{'len C++':>9}{'C++ max':>9}")
    print(head)
    for r in results:
        print(f"{r['grid']:<12}{r['blocked_fraction']:>8.2f}{r['ours_median_ms']:>9.2f}"
              f"{r['ref_median_ms']:>9.2f}{r['time_ratio_median']:>9.2f}"
              f"{r['ours_p90_ms']:>9.2f}{r['ref_p90_ms']:>9.2f}"
              f"{r['ours_length_ratio_max']:>9.4f}{r['ref_length_ratio_median']:>9.4f}"
              f"{r['ref_length_ratio_max']:>9.4f}")
    print("times: median (p90) over queries of the fastest repeat; ours/C++: median per-query "
          "time ratio; len: path length / optimal (ours: max, C++: median and max)")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    defaults = PlannerBenchConfig()
    for field, value in asdict(defaults).items():
        ap.add_argument(f"--{field.replace('_', '-')}", type=type(value), default=value)
    cfg = PlannerBenchConfig(**vars(ap.parse_args(argv)))
    if pyastar2d is None:
        raise SystemExit("bench_planner needs the C++ reference pyastar2d: "
                         "pip install -e '.[bench]' (or pip install pyastar2d)")
    rng = np.random.default_rng(cfg.seed)
    blobs = blob_field(cfg, rng)
    grids = {"empty": np.ones((cfg.size, cfg.size), dtype=bool), "blobs": blobs,
             "blobs+walls": add_walls(blobs, cfg, rng)}
    astar(grids["empty"], (0, 0), (1, 1))  # load the compiled kernel before timing
    results = [bench_grid(name, trav, cfg, rng) for name, trav in grids.items()]
    print_table(results)
    write_json(cfg.out, {"provenance": provenance(asdict(cfg)),
                         "reference": f"pyastar2d {metadata.version('pyastar2d')}",
                         "results": results})
    print(f"wrote {cfg.out}")


if __name__ == "__main__":
    main()
