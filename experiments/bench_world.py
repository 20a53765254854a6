"""Benchmark of the world: house generation, navigability maps, rendering, geodesics.

``python -m experiments.bench_world [--seeds 5] [--frames 60] [--out results/bench_world.json]``
``python -m experiments.bench_world --scan`` (a scan-sized mesh: :mod:`experiments.bench_scan`)
``python -m experiments.bench_world --worlds`` (v1 and v2 houses: :mod:`experiments.world_stats`)

Prints a table and saves JSON with the config, code version and machine. Speeds compared
with each other (lit vs flat shading, MSAA on vs off, FMM vs Dijkstra) are measured in the
same run, interleaved, so that their ratios hold on a noisy machine.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pointnav_env.conventions import GridSpec
from pointnav_env.navmap import NavMap
from pointnav_env.provenance import provenance, write_json
from pointnav_env.render import Renderer
from pointnav_env.scenes.house import generate_house
from pointnav_env.topdown import compute_topdown


@dataclass
class BenchConfig:
    seeds: int = 5
    frames: int = 60
    sizes: tuple[int, ...] = (128, 256, 512)
    geodesic_queries: int = 20
    seed: int = 0
    out: str = "results/bench_world.json"


def _ms(ts: list[float]) -> dict[str, float]:
    a = np.asarray(ts) * 1000
    return {"median_ms": round(float(np.median(a)), 3),
            "p90_ms": round(float(np.percentile(a, 90)), 3), "n": len(a)}


def bench_houses(cfg: BenchConfig) -> dict:
    """Cold (empty mesh cache) and warm generation, with and without the catalog."""
    from pointnav_env.scenes.sweethome import SweetHomeCatalog

    out: dict = {"procedural_only": [], "catalog_cold": [], "catalog_warm": []}
    for s in range(cfg.seeds):
        t = time.perf_counter()
        generate_house(s)
        out["procedural_only"].append(time.perf_counter() - t)
    if SweetHomeCatalog.available():
        with tempfile.TemporaryDirectory() as cache:
            cat = SweetHomeCatalog.open(cache_dir=Path(cache))
            for s in range(cfg.seeds):
                t = time.perf_counter()
                generate_house(s, catalog=cat)
                out["catalog_cold"].append(time.perf_counter() - t)
            warm = SweetHomeCatalog.open(cache_dir=Path(cache))  # disk cache only
            for s in range(cfg.seeds):
                t = time.perf_counter()
                generate_house(s, catalog=warm)
                out["catalog_warm"].append(time.perf_counter() - t)
    return {k: _ms(v) for k, v in out.items() if v}


def bench_maps(cfg: BenchConfig) -> dict:
    nav_t, local_t, cells = [], [], []
    for s in range(cfg.seeds):
        scene = generate_house(s)
        mesh = scene.combined_mesh()
        t = time.perf_counter()
        nav = NavMap.from_mesh(mesh, floor_z=0.0)
        nav_t.append(time.perf_counter() - t)
        cells.append(int(np.prod(nav.grid.shape)))
        b = mesh.bounds
        grid = GridSpec.covering(b[0, :2], b[1, :2], 0.025, 0.2)
        t = time.perf_counter()
        compute_topdown(mesh, grid, 0.0)
        local_t.append(time.perf_counter() - t)
    return {"navmap_0.05m": _ms(nav_t), "topdown_0.025m": _ms(local_t),
            "mean_cells_0.05m": int(np.mean(cells))}


def _poses(nav: NavMap, n: int, rng: np.random.Generator) -> list[tuple[float, float, float]]:
    return [(*map(float, nav.sample_navigable_point(rng)), float(rng.uniform(-np.pi, np.pi)))
            for _ in range(n)]


def bench_render(cfg: BenchConfig) -> dict:
    """Per-frame time of one renderer in three modes: flat + baked lighting (ours), the
    same with pyrender's 4x MSAA, and pyrender's lit shader with the scene's lights and
    4x MSAA (pyrender's default). The modes share one uploaded scene and alternate in
    blocks over several rounds, so that their ratios are fair on a noisy machine."""
    import pyrender

    from pointnav_env import render as R

    rng = np.random.default_rng(cfg.seed)
    scene = generate_house(3)
    nav = NavMap.from_mesh(scene.combined_mesh(), floor_z=0.0)
    poses = _poses(nav, cfg.frames, rng)
    out: dict = {"scene": "house 3", "triangles": scene.num_triangles}
    rounds = 3
    for size in cfg.sizes:
        r = Renderer(size, size, scene=scene)
        r.render(*poses[0])  # upload
        pr = r._pr
        for light in scene.lights[:8]:  # used by the lit mode only
            pose = np.eye(4)
            pose[:3, 3] = light.position
            pr.add(pyrender.PointLight(intensity=light.intensity * 8.0), pose=pose)
        times: dict[str, list[float]] = {"flat_baked": [], "flat_baked_msaa4": [],
                                         "pyrender_lit_msaa4": []}
        block = max(1, len(poses) // rounds)
        for k in tqdm(range(rounds), desc=f"render {size}px", leave=False):
            chunk = poses[k * block:(k + 1) * block]
            for mode in times:
                r.antialias = mode != "flat_baked"
                for x, y, yaw in chunk:
                    if mode == "pyrender_lit_msaa4":
                        gl = R._SharedGL.get(size, size, 4)
                        pr.set_pose(r._cam_node, R.camera_pose_matrix(x, y, yaw, 1.25))
                        t = time.perf_counter()
                        gl.render(pr)
                    else:
                        t = time.perf_counter()
                        r.render(x, y, yaw)
                    times[mode].append(time.perf_counter() - t)
        r.close()
        med = {m: float(np.median(v)) for m, v in times.items()}
        out[f"{size}px"] = {
            **{f"rgb_depth_{m}": _ms(v) for m, v in times.items()},
            "speedup_vs_pyrender_default": round(med["pyrender_lit_msaa4"] / med["flat_baked"], 2),
            "speedup_vs_msaa": round(med["flat_baked_msaa4"] / med["flat_baked"], 2),
            "note": "pyrender reads colour and depth on every frame; RGB-only costs the same"}
    return out


def _dijkstra_field(nav: NavMap, goal) -> np.ndarray:
    """8-connected Dijkstra on the navigable grid (scipy csgraph), for comparison."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    rows, cols = nav.grid.shape
    idx = np.arange(rows * cols).reshape(rows, cols)
    m = nav.navigable
    src, dst, w = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = m[max(0, -dr):rows - max(0, dr), max(0, -dc):cols - max(0, dc)]
        b = m[max(0, dr):, max(0, dc):][:a.shape[0], :a.shape[1]] if dc >= 0 else \
            m[dr:, :cols + dc][:a.shape[0], :a.shape[1]]
        ia = idx[max(0, -dr):rows - max(0, dr), max(0, -dc):cols - max(0, dc)]
        ib = ia + dr * cols + dc
        ok = a & b
        src.append(ia[ok])
        dst.append(ib[ok])
        w.append(np.full(ok.sum(), np.hypot(dr, dc) * nav.grid.resolution))
    s, d, ww = np.concatenate(src), np.concatenate(dst), np.concatenate(w)
    graph = coo_matrix((np.r_[ww, ww], (np.r_[s, d], np.r_[d, s])),
                       shape=(rows * cols,) * 2).tocsr()
    g = nav.grid.world_to_cell(np.asarray(goal))
    return dijkstra(graph, indices=int(idx[g[0], g[1]])).reshape(rows, cols)


def bench_geodesics(cfg: BenchConfig) -> dict:
    """Time per distance field and error against straight-line distance where the segment
    is free (so the true geodesic equals the Euclidean distance)."""
    rng = np.random.default_rng(cfg.seed)
    scene = generate_house(3)
    nav = NavMap.from_mesh(scene.combined_mesh(), floor_z=0.0)
    t_fmm, t_dij, e_fmm, e_dij = [], [], [], []
    for _ in range(cfg.geodesic_queries):
        goal = nav.sample_navigable_point(rng, island=1)
        nav._fields.clear()
        t = time.perf_counter()
        f_fmm = nav.distance_field(goal)
        t_fmm.append(time.perf_counter() - t)
        t = time.perf_counter()
        f_dij = _dijkstra_field(nav, goal)
        t_dij.append(time.perf_counter() - t)
        for _ in range(20):
            a = nav.sample_navigable_point(rng, island=1)
            d = float(np.linalg.norm(a - goal))
            if d < 1.0 or not nav.line_navigable(a, goal):
                continue
            r, c = nav.grid.world_to_cell(a)
            centre = nav.grid.cell_to_world(np.array([r, c]))
            dc = float(np.linalg.norm(centre - goal))
            e_fmm.append((f_fmm[r, c] - dc) / dc)
            e_dij.append((f_dij[r, c] - dc) / dc)
    return {
        "fmm_order2": {**_ms(t_fmm), "rel_error_mean": round(float(np.mean(e_fmm)), 4),
                       "rel_error_p95": round(float(np.percentile(np.abs(e_fmm), 95)), 4)},
        "dijkstra_8conn": {**_ms(t_dij), "rel_error_mean": round(float(np.mean(e_dij)), 4),
                           "rel_error_p95": round(float(np.percentile(np.abs(e_dij), 95)), 4)},
        "grid": list(nav.grid.shape), "pairs": len(e_fmm)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    d = BenchConfig()
    ap.add_argument("--seeds", type=int, default=d.seeds)
    ap.add_argument("--frames", type=int, default=d.frames)
    ap.add_argument("--geodesic-queries", type=int, default=d.geodesic_queries)
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--out", type=str, default=d.out)
    ap.add_argument("--scan", action="store_true",
                    help="benchmark a scan-sized mesh instead (experiments.bench_scan; its "
                         "flags follow --scan)")
    ap.add_argument("--worlds", action="store_true",
                    help="statistics of v1 and v2 houses side by side instead "
                         "(experiments.world_stats; its flags follow --worlds)")
    args = list(sys.argv[1:] if argv is None else argv)
    for flag, module in (("--scan", "experiments.bench_scan"),
                         ("--worlds", "experiments.world_stats")):
        if flag in args:  # every other flag is the other script's (--out included)
            args.remove(flag)
            return importlib.import_module(module).main(args)
    a = ap.parse_args(args)
    cfg = BenchConfig(seeds=a.seeds, frames=a.frames, geodesic_queries=a.geodesic_queries,
                      seed=a.seed, out=a.out)
    result = {"provenance": provenance(asdict(cfg)),
              "env": {"PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM")}}
    for name, fn in (("houses", bench_houses), ("maps", bench_maps), ("render", bench_render),
                     ("geodesics", bench_geodesics)):
        print(f"== {name}", flush=True)
        result[name] = fn(cfg)
        for k, v in result[name].items():
            print(f"  {k}: {v}")
        write_json(cfg.out, result)  # after each part, so an interruption keeps the rest
    print(f"saved {cfg.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
