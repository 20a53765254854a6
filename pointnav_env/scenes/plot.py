"""Pictures of a scene: a top-down plan (rooms, walls, doorways, furniture, navigable
area) beside a few egocentric views. Colours live only here."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pointnav_env.navmap import NavMap
from pointnav_env.png import write_figure
from pointnav_env.scenes.scene import Scene

ROOM_COLORS = {
    "living_room": "#f6e3b4", "kitchen": "#c9e6c0", "bedroom": "#c7d8f0", "bathroom": "#bfe8ea",
    "office": "#e6d0ec", "dining_room": "#f3cfc0", "corridor": "#e4e4e4",
}
STRUCTURE = ("floor", "ceiling", "wall", "door_frame", "window", "mesh")


def plot_scene(scene: Scene, navmap: NavMap, out: str | Path, views: int = 4,
               seed: int = 0, image_size: int = 256) -> Path:
    """Write a PNG: the plan on the left, ``views`` egocentric RGB views on the right, each
    marked on the plan by an arrow. Returns the path written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from pointnav_env.render import Renderer

    g = navmap.grid
    extent = (g.x_min, g.x_max, g.y_min, g.y_max)
    ncols = 2 if views > 1 else 1
    nrows = max(1, (views + 1) // 2)
    fig = plt.figure(figsize=(7 + 3.2 * ncols, max(6.0, 3.2 * nrows)))
    gs = fig.add_gridspec(nrows, 1 + ncols, width_ratios=[2.2] + [1] * ncols)
    ax = fig.add_subplot(gs[:, 0])
    for r in scene.rooms:
        ax.add_patch(Rectangle((r.x0, r.y0), r.x1 - r.x0, r.y1 - r.y0,
                               color=ROOM_COLORS.get(r.room_type, "#eeeeee"), zorder=0))
        ax.text((r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2, r.room_type.replace("_", " "),
                ha="center", va="center", fontsize=7, color="#555555", zorder=5)
    nav = np.ma.masked_where(~navmap.navigable, np.ones(g.shape))
    ax.imshow(nav, extent=extent, cmap="Greens", vmin=0, vmax=2.5, alpha=0.45, zorder=1,
              interpolation="nearest")
    occ = np.ma.masked_where(~navmap.topdown.obstacle, np.ones(g.shape))
    ax.imshow(occ, extent=extent, cmap="Greys", vmin=0, vmax=1.3, zorder=2,
              interpolation="nearest")
    cmap = plt.get_cmap("tab20")
    cats = sorted({o.category for o in scene.objects if o.category not in STRUCTURE})
    for o in scene.objects:
        if o.category in STRUCTURE:
            continue
        (x0, y0, _), (x1, y1, _) = o.mesh.bounds
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=0.8,
                               ec=cmap(cats.index(o.category) % 20), zorder=3))
    for d in scene.doorways:
        ax.plot(*d.center, marker="s", ms=3, color="#b5651d", zorder=4)
    ax.legend(handles=[Rectangle((0, 0), 1, 1, fill=False, ec=cmap(i % 20), label=c)
                       for i, c in enumerate(cats)], fontsize=6, loc="upper left",
              bbox_to_anchor=(1.0, 1.0), frameon=False)
    area = scene.metadata.params.get("area_m2")
    title = f"{scene.metadata.source} seed={scene.metadata.seed}"
    if area:
        title += f"  {area:.0f} m^2, {len(scene.rooms)} rooms"
    ax.set_title(title + f"  navigable {navmap.navigable_area:.0f} m^2", fontsize=8)
    ax.set_xlim(g.x_min, g.x_max)
    ax.set_ylim(g.y_min, g.y_max)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    rng = np.random.default_rng(seed)
    renderer = Renderer(image_size, image_size, scene=scene)
    for k in range(views):
        best = None
        for _ in range(8):  # prefer views that look into the room, not at a nearby wall
            p = navmap.sample_navigable_point(rng, island=1)
            yaw = float(rng.uniform(-np.pi, np.pi))
            rgb, depth = renderer.render(float(p[0]), float(p[1]), yaw)
            score = float(np.median(depth))
            if best is None or score > best[0]:
                best = (score, p, yaw, rgb)
        _, p, yaw, rgb = best
        ax.annotate("", xy=(p[0] + 0.8 * np.cos(yaw), p[1] + 0.8 * np.sin(yaw)), xytext=p,
                    arrowprops={"arrowstyle": "->", "color": "red", "lw": 1.5}, zorder=6)
        ax.text(p[0], p[1], str(k + 1), color="red", fontsize=8, zorder=6)
        va = fig.add_subplot(gs[k // ncols, 1 + k % ncols])
        va.imshow(rgb)
        va.set_title(f"view {k + 1}", fontsize=8)
        va.axis("off")
    renderer.close()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    write_figure(fig, out, dpi=110)
    plt.close(fig)
    return out
