"""Storeys of a scene: the floor heights of a multi-storey building, and which one an episode
is on.

Habitat's episodes never change floor: the start and the goal lie on the storey whose height
is the start's. Navigability, geodesics and the layout ground truth are then computed for
that storey alone (:func:`pointnav_env.scene_sets.bundle_from_scene` with the storey's
``floor_z`` and ``ceiling_z``).

A storey is a height band of upward-facing, near-horizontal surface holding a sizeable share
of the main floor's area, at least ``MIN_STOREY_GAP`` metres from every other storey (table
tops, beds and counters lie within that gap above their floor and never count), with room to
stand above most of it (the top of a ceiling slab, with the next floor just above, does not
count).
"""

from __future__ import annotations

import numpy as np
import trimesh

MIN_STOREY_GAP = 2.2
"""Metres between two storeys' floors (floor to floor of real homes is 2.5 m or more)."""
MIN_STOREY_SHARE = 0.2
"""A storey's floor holds at least this share of the main floor's area (in 5 cm bins)."""
START_ABOVE_FLOOR = 0.5
"""How far above its storey's floor (m) an episode's start may lie (navmesh heights sit a
few cm above a scan's floor; 0.5 m tolerates ramps and uneven scans)."""
CEILING_MARGIN = 0.05
"""The storey above starts this far (m) below its floor height (its floor's top surface)."""
MIN_HEADROOM = 1.5
"""Metres of free space above a storey's floor (the agent's height)."""
_BIN = 0.05
_HEADROOM_SAMPLES = 200


class StoreyError(ValueError):
    """No storey's floor lies at a given height."""


def find_storeys(mesh: trimesh.Trimesh, main_floor_z: float) -> tuple[float, ...]:
    """Floor heights (m, ascending) of the storeys of a world-frame mesh (Z up).

    ``main_floor_z`` (the scene's walkable floor, :func:`~pointnav_env.topdown.
    detect_floor_height`) is always one of them, exactly; the others are the 5 cm height bins
    of upward-facing surface with at least ``MIN_STOREY_SHARE`` of the main floor's bin area,
    at least ``MIN_STOREY_GAP`` from every storey already taken (largest bins first) and with
    ``MIN_HEADROOM`` above most of its surface, each at the area-weighted mean height of its
    bin."""
    if len(mesh.faces) == 0:
        return (float(main_floor_z),)
    up = mesh.face_normals[:, 2] > 0.9
    z, area = mesh.triangles_center[up, 2], mesh.area_faces[up]
    if len(z) == 0:
        return (float(main_floor_z),)
    bins = np.floor((z - z.min()) / _BIN).astype(int)
    per_bin = np.bincount(bins, weights=area)
    mean_z = np.bincount(bins, weights=area * z) / np.maximum(per_bin, 1e-12)
    main_bin = int(np.floor((main_floor_z - z.min()) / _BIN))
    main_area = per_bin[main_bin] if 0 <= main_bin < len(per_bin) else per_bin.max()
    storeys = [float(main_floor_z)]
    for b in np.argsort(-per_bin, kind="stable"):
        if per_bin[b] < MIN_STOREY_SHARE * main_area:
            break
        h = float(mean_z[b])
        if all(abs(h - s) >= MIN_STOREY_GAP for s in storeys) and \
                _has_headroom(mesh, np.nonzero(up)[0][bins == b]):
            storeys.append(h)
    return tuple(sorted(storeys))


def _has_headroom(mesh: trimesh.Trimesh, faces: np.ndarray) -> bool:
    """Whether most of ``faces`` (indices of upward-facing triangles) have ``MIN_HEADROOM``
    of free space above them (one upward ray from each of up to 200 of them)."""
    pick = faces[np.linspace(0, len(faces) - 1, min(len(faces), _HEADROOM_SAMPLES)).astype(int)]
    origins = mesh.triangles_center[pick] + np.array([0.0, 0.0, 0.01])
    dirs = np.tile([0.0, 0.0, 1.0], (len(pick), 1))
    loc, ray, _ = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
    clear = np.full(len(pick), np.inf)
    clear[ray] = loc[:, 2] - origins[ray, 2]
    return bool(np.mean(clear >= MIN_HEADROOM) >= 0.5)


def storey_index(storeys: tuple[float, ...], z: float) -> int:
    """Index of the storey an agent standing at height ``z`` (m) is on: the highest floor
    at most ``START_ABOVE_FLOOR`` below ``z`` (and not above it by more than 0.3 m).

    Raises :class:`StoreyError` naming the storeys when none fits."""
    fits = [i for i, h in enumerate(storeys) if -0.3 <= z - h <= START_ABOVE_FLOOR]
    if not fits:
        found = ", ".join(f"{h:.2f}" for h in storeys)
        raise StoreyError(f"no floor found at the start height z = {z:.2f} m (storeys' floors "
                          f"at {found} m, world frame Z up); is the episode file made for "
                          "this scene, and is the scene's up axis right (--scene-up)?")
    return max(fits, key=lambda i: storeys[i])


def ceiling_of(storeys: tuple[float, ...], index: int) -> float | None:
    """The height (m) above which storey ``index`` ignores geometry: just below the next
    storey's floor; ``None`` for the top storey."""
    if index + 1 >= len(storeys):
        return None
    return storeys[index + 1] - CEILING_MARGIN
