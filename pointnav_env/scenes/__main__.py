"""Picture of a house: ``python -m pointnav_env.scenes --seed 3 [--world v2] --out house.png``.

Writes a top-down plan (rooms, walls, doors, furniture, navigable area) and egocentric
views of a procedural house, or of a scene file with ``--file``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from pointnav_env.navmap import NavMap
from pointnav_env.scenes.catalog_choice import open_catalog_or_none
from pointnav_env.scenes.files import load_scene_file
from pointnav_env.scenes.house import WORLDS, generate_house
from pointnav_env.scenes.plot import plot_scene


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pointnav_env.scenes", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=3, help="house seed (default 3)")
    ap.add_argument("--world", default="v1", choices=WORLDS, help="house generator version")
    ap.add_argument("--file", type=str, default=None, help="a scene file instead of a house")
    ap.add_argument("--up", type=str, default="auto", help="up axis of --file (auto, y, z, ...)")
    ap.add_argument("--out", type=str, default="house.png", help="PNG to write")
    ap.add_argument("--views", type=int, default=4, help="number of egocentric views")
    ap.add_argument("--catalog", type=str, default="auto",
                    help="Sweet Home 3D furniture folder, 'auto' (use it if installed) or 'none'")
    ap.add_argument("--image-size", type=int, default=256, help="view size in pixels")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.file:
        scene = load_scene_file(args.file, up=args.up)
    else:
        scene = generate_house(args.seed, catalog=open_catalog_or_none(args.catalog),
                               world=args.world)
    t1 = time.perf_counter()
    navmap = NavMap.from_mesh(scene.combined_mesh(), floor_z=scene.floor_z)
    t2 = time.perf_counter()
    out = plot_scene(scene, navmap, args.out, views=args.views, seed=args.seed,
                     image_size=args.image_size)
    summary = {
        "out": str(out), "source": scene.metadata.source, "seed": scene.metadata.seed,
        "rooms": [r.room_type for r in scene.rooms], "objects": len(scene.objects),
        "triangles": scene.num_triangles, "navigable_m2": round(navmap.navigable_area, 1),
        "islands": len(navmap.island_list), "build_s": round(t1 - t0, 3),
        "navmap_s": round(t2 - t1, 3), "catalog_models": len(scene.metadata.licenses),
    }
    print(json.dumps(summary, indent=1))
    Path(out).with_suffix(".json").write_text(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
