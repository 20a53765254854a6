"""A small Habitat-layout dataset made from our own houses, exported as scan-like ``.glb``
files, for testing the Habitat path end to end without Gibson on disk.

Each scene is one or two procedural houses stacked into storeys (the second ``STOREY_HEIGHT``
above the first, shifted sideways), exported in Habitat's frame (Y up, the ground floor at
``y = GROUND_Y``, not 0) with the defects real scans have, made on purpose:

* lighting baked into the vertex colours (scans carry theirs), textures as glTF base colour;
* no ceiling on the top storey and over one room below (the sky renders black);
* holes in the floors (disks of 0.3-0.45 m, the agent must not walk into them) and in walls
  (above the body band);
* a patch of floor triangles and a tenth of the wall triangles wound the wrong way (normals
  flipped), fixed on load by :mod:`pointnav_env.scenes.repair`;
* vertex noise (``VERTEX_NOISE`` m), so no surface is exactly planar.

The folders are Habitat's: ``scene_datasets/<name>/<Scene>.glb`` and
``datasets/pointnav/<name>/v1/<split>/<split>.json.gz`` (``{"episodes": []}``) with the
episodes in ``content/<Scene>.json.gz``, scene ids starting ``data/scene_datasets/`` as in
Habitat's Gibson files. Episodes follow Habitat's generator rules on each storey's navmap of
the exported scan (read back as the env reads it); their ``info.geodesic_distance`` is the
geodesic in the clean house before the defects, as a Habitat file's comes from another
navigability model than ours (episodes where the two differ by more than 10 % are dropped).
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from pointnav_env.conventions import world_to_habitat
from pointnav_env.episode_sampling import EpisodeRules, generate_episodes
from pointnav_env.episode_types import DIFFICULTIES, PointNavEpisode
from pointnav_env.provenance import provenance, write_atomic
from pointnav_env.scene_sets import HABITAT_FILES, bundle_from_scene, load_scene
from pointnav_env.scenes.lighting import baked_colors
from pointnav_env.scenes.scene import Scene, SceneObject

STOREY_HEIGHT = 3.3
"""Metres from one storey's floor to the next (our houses' walls are at most 3.0 m)."""
GROUND_Y = -0.9
"""Habitat y (m) of the ground floor: scans rarely put their floor at 0."""
VERTEX_NOISE = 0.003
"""Standard deviation (m) of the vertex noise."""
SCENE_PREFIX = "data/scene_datasets/"


@dataclass(frozen=True)
class ScanSpec:
    """One exported scene: its name and the house seeds of its storeys, bottom first."""

    name: str
    house_seeds: tuple[int, ...]


def default_specs(split: str, scenes: int = 2) -> list[ScanSpec]:
    """The ``scenes`` scenes of a split: two-storey scans, seeds from the split's procedural
    range (train 0.., val 1,000,000..), so no house is in two splits."""
    base = {"train": 500, "val": 1_000_500}[split]
    return [ScanSpec(f"Scan{base + 2 * k}", (base + 2 * k, base + 2 * k + 1))
            for k in range(scenes)]


def _stack(specs: ScanSpec) -> tuple[list[Scene], list[np.ndarray]]:
    """The storeys' houses and each one's offset (x, y, z) in the world frame (Z up)."""
    houses = [load_scene(f"house/{s}", catalog="none") for s in specs.house_seeds]
    offsets = [np.array([0.7 * k, -0.5 * k, STOREY_HEIGHT * k]) for k in range(len(houses))]
    return houses, offsets


def _disks(rng: np.random.Generator, house: Scene, count: int, radius: tuple[float, float],
           margin: float = 1.0) -> list[tuple[float, float, float]]:
    """(x, y, r) disks inside rooms, at least ``margin`` + r from their walls."""
    rooms = [r for r in house.rooms
             if min(r.x1 - r.x0, r.y1 - r.y0) > 2 * (margin + radius[1]) + 0.2]
    out = []
    for room in rooms[:count]:
        r = float(rng.uniform(*radius))
        out.append((float(rng.uniform(room.x0 + margin + r, room.x1 - margin - r)),
                    float(rng.uniform(room.y0 + margin + r, room.y1 - margin - r)), r))
    return out


def _in_disks(xy: np.ndarray, disks) -> np.ndarray:
    hit = np.zeros(len(xy), bool)
    for x, y, r in disks:
        hit |= np.hypot(xy[:, 0] - x, xy[:, 1] - y) < r
    return hit


def _damaged(obj: SceneObject, holes, flips, rng: np.random.Generator, top: bool,
             open_room: str | None) -> trimesh.Trimesh | None:
    """The object's mesh with its defects (``None``: the object is removed)."""
    if obj.category == "ceiling" and (top or obj.room == open_room):
        return None
    m = obj.mesh.copy()
    faces = np.asarray(m.faces).copy()
    centers = m.triangles_center
    keep = np.ones(len(faces), bool)
    if obj.category == "floor":
        keep &= ~_in_disks(centers[:, :2], holes)
        flip = _in_disks(centers[:, :2], flips)
    elif obj.category == "wall":
        flip = rng.random(len(faces)) < 0.1
    else:
        flip = np.zeros(len(faces), bool)
    faces[flip] = faces[flip][:, ::-1]
    m.faces = faces
    m.update_faces(keep)
    return m if len(m.faces) else None


def _wall_holes(m: trimesh.Trimesh, rng: np.random.Generator) -> trimesh.Trimesh:
    """A 0.6 m x 0.4 m hole at 1.7-2.1 m in a wall (above the body band)."""
    m = m.subdivide_to_size(0.2)
    c = m.triangles_center
    x0 = float(rng.uniform(c[:, 0].min(), c[:, 0].max()))
    y0 = float(rng.uniform(c[:, 1].min(), c[:, 1].max()))
    near = (np.abs(c[:, 0] - x0) < 0.3) & (np.abs(c[:, 1] - y0) < 0.3)
    m.update_faces(~(near & (c[:, 2] > 1.7) & (c[:, 2] < 2.1)))
    return m


def _export_geometry(obj: SceneObject, mesh: trimesh.Trimesh, color: np.ndarray,
                     offset: np.ndarray, rng: np.random.Generator) -> trimesh.Trimesh:
    """One object as a Habitat-frame (Y up) trimesh with baked colours or its texture."""
    v = np.asarray(mesh.vertices) + offset
    v = world_to_habitat(v + _noise_field(v, rng))
    out = trimesh.Trimesh(v, mesh.faces, process=False)
    same_vertices = len(mesh.vertices) == len(obj.mesh.vertices)
    if obj.texture is not None and obj.uv is not None and same_vertices:
        uv = np.asarray(obj.uv, np.float64).copy()
        uv[:, 1] = 1.0 - uv[:, 1]  # back to glTF's convention (v up)
        tint = np.clip(color[:, :3].mean(0) * 255, 0, 255)
        material = trimesh.visual.material.PBRMaterial(
            baseColorTexture=Image.fromarray(obj.texture.image[..., :3]),
            baseColorFactor=[*tint.astype(np.uint8).tolist(), 255], metallicFactor=0.0,
            roughnessFactor=1.0, doubleSided=True)
        out.visual = trimesh.visual.TextureVisuals(uv=uv, material=material)
    else:
        rgba = (np.clip(color, 0, 1) * 255).astype(np.uint8) if same_vertices else \
            np.tile((np.clip(color.mean(0), 0, 1) * 255).astype(np.uint8), (len(v), 1))
        out.visual = trimesh.visual.ColorVisuals(out, vertex_colors=rgba)
    return out


def export_scan(spec: ScanSpec, path: Path, seed: int) -> dict:
    """Write ``spec`` as a scan-like ``.glb`` (Habitat frame); returns what was done."""
    rng = np.random.default_rng(seed)
    houses, offsets = _stack(spec)
    glb = trimesh.Scene()
    defects = {"floor_holes": 0, "wall_holes": 0, "removed_ceilings": 0, "flip_patches": 0}
    for level, (house, offset) in enumerate(zip(houses, offsets, strict=False)):
        top = level == len(houses) - 1
        holes = _disks(rng, house, 2, (0.3, 0.45))
        flips = _disks(rng, house, 1, (0.6, 0.8))
        open_room = house.rooms[-1].name if house.rooms and not top else None
        walls = [i for i, o in enumerate(house.objects) if o.category == "wall"]
        holed_walls = set(rng.choice(walls, size=min(2, len(walls)), replace=False).tolist())
        colors = baked_colors(house)
        for i, obj in enumerate(house.objects):
            mesh = _damaged(obj, holes, flips, rng, top, open_room)
            if mesh is None:
                defects["removed_ceilings"] += 1
                continue
            if i in holed_walls:
                mesh = _wall_holes(mesh, rng)
                defects["wall_holes"] += 1
            geo = _export_geometry(obj, mesh, colors[i], offset + _ground(), rng)
            glb.add_geometry(geo, node_name=f"storey{level}/{obj.name}",
                             geom_name=f"storey{level}/{obj.name}")
        defects["floor_holes"] += len(holes)
        defects["flip_patches"] += len(flips)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, glb.export(file_type="glb"))
    return {"houses": list(spec.house_seeds), "triangles": int(sum(
        len(g.faces) for g in glb.geometry.values())), **defects}


def _noise_field(points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) displacements, a smooth random function of position (std ~ VERTEX_NOISE):
    coincident vertices move together, so shared edges stay shared and surfaces stay
    connected (as in an indexed scan mesh)."""
    waves = rng.uniform(8.0, 20.0, (6, 3, 3)) * rng.choice([-1.0, 1.0], (6, 3, 3))
    phase = rng.uniform(0.0, 2 * np.pi, (6, 3))
    arg = np.einsum("nd,kad->nka", points, waves) + phase  # (N, 6 waves, 3 axes)
    return VERTEX_NOISE * np.sqrt(12.0) * np.sin(arg).mean(axis=1)


def _ground() -> np.ndarray:
    """World-frame (Z up) shift that puts the ground floor at Habitat y = GROUND_Y."""
    return np.array([0.0, 0.0, GROUND_Y])


def scan_episodes(spec: ScanSpec, glb: Path, scene_id: str, per_difficulty: int, seed: int,
                  rules: EpisodeRules | None = None) -> tuple[list[PointNavEpisode], dict]:
    """Episodes on every storey of the exported scan, ``per_difficulty`` of each difficulty
    the storey can give (its house may have no hard ones), with the clean house's geodesic."""
    rules = rules or EpisodeRules()
    scan = load_scene(str(glb), files=HABITAT_FILES)
    houses, offsets = _stack(spec)
    episodes, counts = [], {}
    for level, (house, offset) in enumerate(zip(houses, offsets, strict=False)):
        navmap = bundle_from_scene(str(glb), scan, storey=level).navmap
        clean = bundle_from_scene(f"house/{spec.house_seeds[level]}", house).navmap
        shift = offset[:2]
        rng = np.random.default_rng([seed, level])
        with warnings.catch_warnings():  # a small house has no hard episodes: fewer kept
            warnings.simplefilter("ignore", UserWarning)
            drawn = generate_episodes(navmap, scene_id, rng, 6 * per_difficulty, rules,
                                      balanced=True, id_prefix=f"storey{level}-",
                                      skip_unavailable=True)
        kept = []
        for ep in drawn:
            geo = clean.geodesic_distance(np.array(ep.start_position[:2]) - shift,
                                          np.array(ep.goal_position[:2]) - shift)
            if np.isfinite(geo) and abs(geo - ep.geodesic_distance) <= 0.1 * geo and geo >= 1.0:
                kept.append(_with_geodesic(ep, float(geo)))
        by_d = {d: [e for e in kept if e.difficulty == d][:per_difficulty] for d in DIFFICULTIES}
        counts[f"storey{level}"] = {d: len(v) for d, v in by_d.items()}
        episodes += [e for d in DIFFICULTIES for e in by_d[d]]
    return episodes, counts


def _with_geodesic(ep: PointNavEpisode, geo: float) -> PointNavEpisode:
    from pointnav_env.conventions import difficulty_of

    return PointNavEpisode(ep.episode_id, ep.scene_id, ep.start_position, ep.start_yaw,
                           ep.goal_position, geo, difficulty_of(geo), ep.goal_radius)


def write_dataset(out: Path, name: str = "scans", per_difficulty: int = 4, seed: int = 0,
                  splits: tuple[str, ...] = ("train", "val"), scenes: int = 2) -> dict:
    """Write the whole dataset under ``out`` (Habitat's layout); returns its summary, also
    written as ``out/scan_dataset.json``. Existing scene files are reused."""
    from pointnav_env.episode_io import save_episodes

    summary: dict = {"name": name, "per_difficulty": per_difficulty, "seed": seed, "splits": {}}
    for split in splits:
        split_dir = out / "datasets" / "pointnav" / name / "v1" / split
        written = {}
        for k, spec in enumerate(default_specs(split, scenes)):
            glb = out / "scene_datasets" / name / f"{spec.name}.glb"
            info = export_scan(spec, glb, seed=seed * 1000 + k) if not glb.is_file() else {}
            scene_id = f"{SCENE_PREFIX}{name}/{spec.name}.glb"
            eps, counts = scan_episodes(spec, glb, scene_id, per_difficulty, seed)
            save_episodes(split_dir / "content" / f"{spec.name}.json.gz", eps,
                          metadata={"scene_frame": "habitat", "dataset": name, "split": split,
                                    "geodesic": "clean house, before the defects"})
            written[spec.name] = {**info, "episodes": counts}
        write_atomic(split_dir / f"{split}.json.gz",
                     _gz({"episodes": [], "indopointnav": {"scene_frame": "habitat",
                                                           "provenance": provenance()}}))
        summary["splits"][split] = written
    write_atomic(out / "scan_dataset.json", json.dumps(summary, indent=1) + "\n")
    return summary


def _gz(doc: dict) -> bytes:
    import gzip

    return gzip.compress(json.dumps(doc).encode(), mtime=0)
