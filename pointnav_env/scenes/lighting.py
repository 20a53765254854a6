"""Baked lighting: per-vertex shading from point lights and ambient light, multiplied into
the albedo so that the renderer can draw with flat (unlit) shading, about 3x faster than
pyrender's lit shader on a CPU.

Model (per vertex, with unit normal n): ``L = ambient + sky * max(n_z, 0) + (1 - ambient) *
sum_lights I * max(0, n . l) / (1 + (d / falloff)^2)``, where a light only reaches the
vertices inside its room (walls cast the big shadows). Window panes are self-lit.
"""

from __future__ import annotations

import numpy as np

from pointnav_env.scenes.scene import Light, Scene, SceneObject

FALLOFF_M = 3.0
SKY = 0.08
SELF_LIT = ("window",)


def vertex_normals(obj: SceneObject) -> np.ndarray:
    """(N, 3) unit normals: the face normal where every face owns its vertices, else the
    mesh's area-weighted vertex normals."""
    m = obj.mesh
    if len(m.vertices) == 3 * len(m.faces) and np.array_equal(
            m.faces.ravel(), np.arange(3 * len(m.faces))):
        return np.repeat(m.face_normals, 3, axis=0)
    return np.asarray(m.vertex_normals)


def default_lights(scene: Scene, spacing: float = 4.0) -> list[Light]:
    """Ceiling lights on a grid over the scene's bounds, for scenes that bring none."""
    (x0, y0, _), (x1, y1, z1) = scene.bounds
    nx, ny = max(1, round((x1 - x0) / spacing)), max(1, round((y1 - y0) / spacing))
    z = min(z1 - 0.2, scene.floor_z + 2.4)
    return [Light((x0 + (i + 0.5) * (x1 - x0) / nx, y0 + (j + 0.5) * (y1 - y0) / ny, z), 0.9)
            for i in range(nx) for j in range(ny)]


def light_factors(scene: Scene, points: np.ndarray, normals: np.ndarray,
                  lights: list[Light] | None = None) -> np.ndarray:
    """(N, 3) linear RGB light factors for world points (N, 3) with unit normals (N, 3)."""
    lights = scene.lights if lights is None else lights
    rooms = {r.name: r for r in scene.rooms}
    total = np.zeros((len(points), 3), np.float64)
    for light in lights:
        d = np.asarray(light.position) - points
        dist = np.linalg.norm(d, axis=1) + 1e-9
        lam = np.clip((normals * d).sum(axis=1) / dist, 0.0, None)
        e = light.intensity * lam / (1.0 + (dist / FALLOFF_M) ** 2)
        if light.room is not None and light.room in rooms:
            e = e * rooms[light.room].contains(points[:, :2], margin=0.25)
        total += e[:, None] * np.asarray(light.color)[None, :]
    sky = SKY * np.clip(normals[:, 2], 0.0, None)
    ambient = _ambient_at(scene, points) if scene.room_ambient else scene.ambient
    return ambient + sky[:, None] + (1.0 - ambient) * total


def _ambient_at(scene: Scene, points: np.ndarray) -> np.ndarray:
    """(N, 1) ambient level at world points (N, 3): their room's ``room_ambient`` (a point
    within 0.25 m of several rooms takes the last), else the scene's ``ambient``."""
    out = np.full((len(points), 1), scene.ambient, np.float64)
    for room in scene.rooms:
        if room.name in scene.room_ambient:
            out[room.contains(points[:, :2], margin=0.25)] = scene.room_ambient[room.name]
    return out


def baked_colors(scene: Scene, lights: list[Light] | None = None) -> list[np.ndarray]:
    """Per object, (N, 4) float32 RGBA in [0, 1]: albedo x light factor (the albedo alone
    for an unlit scene, ``scene.lit`` False)."""
    if not scene.lit:
        return [_rgba(obj.albedo) for obj in scene.objects]
    if lights is None:
        lights = scene.lights or default_lights(scene)
    out = []
    for obj in scene.objects:
        albedo = obj.albedo
        if obj.category in SELF_LIT:
            lit = albedo
        else:
            f = light_factors(scene, np.asarray(obj.mesh.vertices), vertex_normals(obj), lights)
            lit = albedo * f
        out.append(_rgba(lit))
    return out


def _rgba(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) linear colours -> (N, 4) float32 RGBA, clipped to [0, 1], opaque."""
    rgba = np.ones((len(rgb), 4), np.float32)
    rgba[:, :3] = np.clip(rgb, 0.0, 1.0)
    return rgba
