"""Benchmark of a scan-sized mesh: load time, memory, maps and ms per frame at 128 px, and
what drawing it decimated does to speed and to the pictures (depth error against the full
mesh), with the follower's SPL as a check that the task is unchanged.

    python -m experiments.bench_world --scan [--subdivide 2] [--decimate 150000]
    python -m experiments.bench_scan          (the same)

The scan is the first ``val`` scene of :mod:`pointnav_env.scan_dataset` (two storeys, holes,
flipped triangles), each triangle subdivided ``--subdivide`` times (x4 each: 35 k -> 560 k
triangles at 2, 2.2 M at 3), written as a Y-up ``.glb`` and read as a Habitat scene (file
frame kept, winding repaired). The same poses are rendered on the original scan, the
subdivided one and its decimation (``--decimate`` triangles, drawn only: maps and collisions
keep the full mesh), in alternating blocks in one run (one GL context re-uploads a scene's
geometry when the scene changes); the decimated frames' depth is compared with the full
mesh's, and the shortest-path follower plays the same episodes on each. Prints a table and saves
JSON
with the config, code version and machine.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
from tqdm import tqdm

from pointnav_env.provenance import provenance, write_json


def _rss_mb() -> float:
    """This process's resident memory now, MB (Linux /proc)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def subdivided_scan(src: Path, dst: Path, times: int) -> int:
    """Write ``src`` with every triangle split ``times`` times (x4 each) as ``dst``; vertex
    colours kept, textures replaced by their mean colour. Returns the triangle count."""
    loaded = trimesh.load(str(src), force="scene")
    out = trimesh.Scene()
    for name, g in loaded.geometry.items():
        colors = g.visual.to_color().vertex_colors if hasattr(g.visual, "to_color") else None
        m = trimesh.Trimesh(g.vertices, g.faces, vertex_colors=colors, process=False)
        for _ in range(times):
            m = m.subdivide()
        out.add_geometry(m, node_name=name, geom_name=name)
    dst.write_bytes(out.export(file_type="glb"))
    return int(sum(len(g.faces) for g in out.geometry.values()))


def depth_error(depth: np.ndarray, reference: np.ndarray) -> dict[str, float]:
    """How far depth frames (N, H, W) metres lie from reference frames of the same poses:
    the mean absolute difference (m) and the share of pixels more than 5 cm off, over
    pixels where either frame sees something (0 = nothing hit)."""
    seen = (depth > 0) | (reference > 0)
    diff = np.abs(depth - reference)[seen]
    return {"depth_mae_m": float(diff.mean()) if diff.size else 0.0,
            "depth_off_5cm": float((diff > 0.05).mean()) if diff.size else 0.0}


def _follower_spl(scene_path: str, episodes, max_triangles: int | None) -> dict[str, float]:
    import dataclasses

    import gymnasium as gym

    import pointnav_env  # noqa: F401
    from pointnav_env.follower import ShortestPathFollower

    eps = [dataclasses.replace(e, scene_id=scene_path) for e in episodes]
    env = gym.make("IndoPointNav-v0", episodes=eps, scene_frame="habitat", sensors=("rgb",),
                   max_triangles=max_triangles, disable_env_checker=True)
    spl, success, errors = [], [], []
    for k in range(len(eps)):
        try:
            env.reset(seed=k, options={"episode": eps[k]})
        except ValueError as e:  # the mesh changed the navigable floor: count it, go on
            errors.append(str(e))
            continue
        follower, done = ShortestPathFollower(env.unwrapped), False
        while not done:
            _, _, term, trunc, info = env.step(follower.act())
            done = term or trunc
        spl.append(info["spl"])
        success.append(info["success"])
    env.close()
    return {"follower_spl": float(np.sum(spl) / len(eps)),
            "follower_success": float(np.sum(success) / len(eps)),
            "follower_errors": len(errors), "follower_error_messages": errors}


def run(subdivide: int = 2, decimate: int = 150_000, frames: int = 60, episodes: int = 6,
        seed: int = 0, out: str = "results/bench_scan.json") -> dict:
    from pointnav_env.render import Renderer
    from pointnav_env.scan_dataset import default_specs, export_scan, scan_episodes
    from pointnav_env.scene_sets import bundle_from_scene
    from pointnav_env.scenes.files import load_scene_file

    tmp = Path(tempfile.mkdtemp(prefix="bench_scan_"))
    spec = default_specs("val", 1)[0]
    base = tmp / "scan.glb"
    export_scan(spec, base, seed)
    big = tmp / "scan_big.glb"
    subdivided_scan(base, big, subdivide)
    eps, _ = scan_episodes(spec, base, str(base), max(1, episodes // 6), seed)
    variants = {"scan": (base, None), "scan-sized": (big, None),
                f"scan-sized decimated to {decimate}": (big, decimate)}
    rows, scenes, renderers = {}, {}, {}
    for name, (path, limit) in variants.items():
        gc.collect()
        rss0, t0 = _rss_mb(), time.perf_counter()
        scene = load_scene_file(path, up="y", keep_frame=True, repair=True, max_triangles=limit)
        load_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        bundle = bundle_from_scene(str(path), scene)
        maps_s = time.perf_counter() - t0
        scenes[name] = (scene, bundle)
        rows[name] = {"file_mb": path.stat().st_size / 1e6,
                      "triangles": scene.drawn().num_triangles,
                      "load_s": load_s, "maps_s": maps_s, "rss_added_mb": _rss_mb() - rss0}
        renderers[name] = Renderer(128, 128, scene=scene)
    rng = np.random.default_rng(seed)
    nav = scenes["scan"][1].navmap
    poses = [(*nav.sample_navigable_point(rng), float(rng.uniform(-np.pi, np.pi)))
             for _ in range(frames)]
    times: dict[str, list[float]] = {n: [] for n in variants}
    depths: dict[str, list[np.ndarray]] = {n: [] for n in variants}
    half = [poses[: frames // 2], poses[frames // 2:]]
    # in blocks, two rounds: switching scenes on the process's one GL context re-uploads the
    # geometry, so each block starts with an untimed frame
    for block in tqdm([(n, h) for h in half for n in variants], desc="render blocks",
                      dynamic_ncols=True):
        name, block_poses = block
        r, floor = renderers[name], scenes[name][1].floor_z
        r.render(*block_poses[0], floor_z=floor)
        for x, y, yaw in block_poses:
            t0 = time.perf_counter()
            _, depth = r.render(x, y, yaw, floor_z=floor)
            times[name].append(time.perf_counter() - t0)
            depths[name].append(depth)
    full = np.stack(depths["scan-sized"])
    for name, (path, limit) in variants.items():
        rows[name]["render_ms_128"] = 1000 * float(np.median(times[name]))
        rows[name].update(depth_error(np.stack(depths[name]), full))
        rows[name].update(_follower_spl(str(path), eps, limit))
    result = {"rows": rows, "episodes": len(eps), "frames": frames,
              "provenance": provenance({"subdivide": subdivide, "decimate": decimate,
                                        "frames": frames, "seed": seed})}
    write_json(out, result)
    _print(rows)
    return result


def _print(rows: dict[str, dict]) -> None:
    cols = ["triangles", "file_mb", "load_s", "maps_s", "rss_added_mb", "render_ms_128",
            "depth_mae_m", "depth_off_5cm", "follower_success", "follower_spl"]
    print("| mesh | " + " | ".join(cols) + " |\n|" + " --- |" * (len(cols) + 1))
    for name, r in rows.items():
        cells = [f"{r[c]:.0f}" if c == "triangles" else f"{r[c]:.3g}" for c in cols]
        print(f"| {name} | " + " | ".join(cells) + " |")


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    p = argparse.ArgumentParser(prog="python -m experiments.bench_scan",
                                description=__doc__.split("\n")[0])
    p.add_argument("--subdivide", type=int, default=2, help="x4 triangles per step")
    p.add_argument("--decimate", type=int, default=150_000, help="triangles after decimation")
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--episodes", type=int, default=6, help="follower episodes (both storeys)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results/bench_scan.json")
    a = p.parse_args(argv)
    run(a.subdivide, a.decimate, a.frames, a.episodes, a.seed, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
