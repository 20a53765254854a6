"""Scenes from mesh files a user brings: .glb / .gltf / .obj / .ply / .stl / .off.

The file's geometry is rotated so that its up axis becomes the world's +Z, optionally
scaled, and shifted so that the detected floor lies at z = 0 (the world convention). The up
axis is ``"auto"`` by default: the axis carrying the most horizontal surface area (floors
and ceilings), signed so that the upward-facing area lies below the downward-facing one.
glTF files are nominally Y-up, but scene exports are often Z-up (Habitat's test scenes are),
so guessing from the geometry is safer than trusting the format; pass ``up=`` to override.

Habitat's datasets keep the file's own frame (``keep_frame=True``: Y up rotated to Z up, no
shift), since their episode files give positions in it; scans are then repaired
(``repair=True``: :mod:`pointnav_env.scenes.repair`). A file's colours and textures render
as they are (``Scene.lit`` is False): scans carry their lighting baked in, and Habitat
renders them unlit.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import trimesh

from pointnav_env.conventions import UpAxis, up_axis_rotation
from pointnav_env.scenes.repair import repair_winding
from pointnav_env.scenes.scene import Scene, SceneMetadata, SceneObject, Texture
from pointnav_env.storeys import find_storeys
from pointnav_env.topdown import NoFloorError, detect_floor_height

SUPPORTED_SUFFIXES = (".glb", ".gltf", ".obj", ".ply", ".stl", ".off")
MAX_EXTENT_M = 200.0  # a scene wider than this is refused (mm/cm units, or a whole site)
ZERO_AREA_M2 = 1e-12  # triangles of at most this area (m^2, in the file's units) are dropped
_KEYWORDS = {"floor": "floor", "ground": "floor", "wall": "wall", "ceiling": "ceiling",
             "door": "door_frame", "window": "window", "table": "table", "chair": "chair",
             "bed": "bed", "sofa": "sofa", "couch": "sofa"}


class SceneFileError(ValueError):
    """A scene file is missing, unreadable or unusable; the message says which and why."""


def guess_up_axis(mesh: trimesh.Trimesh) -> UpAxis:
    """Guess the up axis of an indoor scene from its surfaces.

    The axis is the one carrying the most surface area facing along it (floors, ceilings,
    table tops). Its sign puts the bulk of the surface area in the lower half, as furniture
    and floor slabs make it in rooms; if the area is balanced (an empty box), upward-facing
    normals are taken to lie below downward-facing ones (a room seen from inside)."""
    n, area, centers = mesh.face_normals, mesh.area_faces, mesh.triangles_center
    k = int(np.argmax([area[np.abs(n[:, i]) > 0.95].sum() for i in range(3)]))
    name = "xyz"[k]
    lo, hi = mesh.bounds[0, k], mesh.bounds[1, k]
    mean = float(np.average(centers[:, k], weights=area + 1e-12))
    if abs(mean - (lo + hi) / 2) > 0.02 * max(hi - lo, 1e-9):
        positive = mean < (lo + hi) / 2
    else:
        up_mask, down_mask = n[:, k] > 0.95, n[:, k] < -0.95
        positive = True
        if up_mask.any() and down_mask.any():
            positive = (np.average(centers[up_mask, k], weights=area[up_mask])
                        <= np.average(centers[down_mask, k], weights=area[down_mask]))
    return name if positive else f"-{name}"  # type: ignore[return-value]


def _category(name: str) -> str:
    low = name.lower()
    for key, cat in _KEYWORDS.items():
        if key in low:
            return cat
    return "mesh"


def _visual_parts(mesh: trimesh.Trimesh, name: str
                  ) -> tuple[np.ndarray, Texture | None, np.ndarray | None]:
    """Albedo (N, 4) uint8 per vertex, and a texture with UVs if the mesh has one."""
    n = len(mesh.vertices)
    vis = mesh.visual
    if isinstance(vis, trimesh.visual.texture.TextureVisuals):
        mat = vis.material
        image = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
        base = getattr(mat, "baseColorFactor", None)
        if base is None and image is None:  # an MTL's diffuse colour (Kd) alone
            base = getattr(mat, "main_color", None)
        color = np.full((n, 4), 255, np.uint8)
        if base is not None:  # glTF: baseColorFactor multiplies the texture
            b = np.asarray(base, float).ravel()
            b = b * 255 if b.max() <= 1.0 else b
            color[:, :len(b[:4])] = np.clip(b[:4], 0, 255).astype(np.uint8)
        if image is not None and vis.uv is not None and len(vis.uv) == n:
            img = np.asarray(image.convert("RGB"))
            uv = np.asarray(vis.uv, np.float32).copy()
            uv[:, 1] = 1.0 - uv[:, 1]  # glTF/OBJ v goes up; pyrender samples images top-down
            return color, Texture(f"{name}:texture", np.ascontiguousarray(img)), uv
        if image is not None:  # a texture without coordinates: its mean colour
            mean = np.asarray(image.convert("RGB"), np.float64).reshape(-1, 3).mean(0)
            color[:, :3] = np.clip(np.round(color[:, :3] * mean / 255.0), 0, 255)
        return color, None, None
    vc = np.asarray(vis.vertex_colors) if hasattr(vis, "vertex_colors") else None
    if vc is None or len(vc) != n:
        vc = np.full((n, 4), 200, np.uint8)
    return vc.astype(np.uint8), None, None


def load_scene_file(path: str | Path, up: UpAxis | str = "auto", scale: float = 1.0,
                    keep_frame: bool = False, repair: bool = False,
                    max_triangles: int | None = None) -> Scene:
    """Load a mesh file as a :class:`Scene`.

    Args:
        path: the file (.glb, .gltf, .obj, .ply, .stl, .off).
        up: the file's up axis ("x", "y", "z", "-x", "-y", "-z"), or "auto" to guess it.
        scale: multiplies all coordinates (for files not in metres).
        keep_frame: keep the file's coordinates (only rotated so that ``up`` is +Z):
            ``floor_z`` is then the detected floor's height, not 0. Habitat datasets need
            it: their episodes give positions in the scene file's frame.
        repair: make triangle winding consistent per surface (scans; see
            :mod:`pointnav_env.scenes.repair`); how many faces changed is recorded in
            ``metadata.params["repaired_faces"]``.
        max_triangles: draw a larger file decimated to about this many triangles (quadric
            edge collapse, fast-simplification through trimesh; every part in proportion;
            vertex colours carried over from the nearest original vertex, textures
            replaced by their mean colour) as ``Scene.render_objects``. Navigability,
            collisions and maps keep the full mesh. For scan-sized meshes whose rendering
            is too slow (``experiments.bench_world --scan``).

    Raises:
        SceneFileError: missing, unsupported, unreadable or empty file, no floor, or a
            scene wider than :data:`MAX_EXTENT_M`. Triangles with NaN or infinite vertices
            are dropped with a warning (``metadata.params["dropped_nonfinite_triangles"]``),
            zero-area ones silently (``"dropped_zero_area_triangles"``).
    """
    p = Path(path)
    if not p.exists():
        raise SceneFileError(f"scene file {str(p)!r} does not exist; check the path "
                             f"(relative paths are relative to {Path.cwd()})")
    if p.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise SceneFileError(f"scene file {str(p)!r} has unsupported type {p.suffix!r}; "
                             f"supported: {', '.join(SUPPORTED_SUFFIXES)}")
    if scale <= 0:
        raise SceneFileError(f"scale must be positive, got {scale}")
    try:
        loaded = trimesh.load(str(p), force="scene")
    except Exception as e:
        raise SceneFileError(f"could not read scene file {str(p)!r}: {e}. Is it a valid "
                             f"{p.suffix} file?") from e
    meshes, dropped, degenerate = _clean_parts(
        [(n, g) for n, g in _world_geometry(loaded) if len(g.faces)])
    if not meshes:
        raise SceneFileError(f"scene file {str(p)!r} holds no triangles"
                             + (f" with finite coordinates ({dropped} have NaN or infinite "
                                "vertices)" if dropped else ""))
    if dropped:
        warnings.warn(f"scene file {str(p)!r}: dropped {dropped} triangles with NaN or "
                      "infinite vertex coordinates", stacklevel=2)
    if p.suffix.lower() == ".obj":
        _apply_obj_vertex_colors(p, meshes)
    total = sum(len(g.faces) for _, g in meshes)
    drawn = None
    if max_triangles is not None and total > max_triangles:
        drawn = [(name, _decimated(g, max_triangles / total)) for name, g in meshes]
    repaired = sum(repair_winding(g) for _, g in meshes) if repair else 0
    combined = trimesh.util.concatenate([trimesh.Trimesh(g.vertices, g.faces, process=False)
                                         for _, g in meshes])
    up_axis = guess_up_axis(combined) if up == "auto" else up
    rot = up_axis_rotation(up_axis)  # raises ValueError on a bad name
    rot[:3, :3] *= scale
    combined.apply_transform(rot)
    _check_extent(combined, p)
    try:
        floor_z = detect_floor_height(combined)
    except NoFloorError as e:
        raise SceneFileError(f"scene file {str(p)!r} (up axis {up_axis!r}): {e}") from e
    shift = np.eye(4)
    if not keep_frame:
        shift[2, 3] = -floor_z
    objects = _scene_objects(meshes, shift @ rot, p.name)
    render_objects = None if drawn is None else _scene_objects(drawn, shift @ rot, p.name)
    meta = SceneMetadata(source=f"file:{p.resolve()}", params={
        "up": up_axis, "up_requested": up, "scale": scale, "floor_offset": float(floor_z),
        "keep_frame": keep_frame, "repaired_faces": repaired, "file_triangles": total,
        "dropped_nonfinite_triangles": dropped, "dropped_zero_area_triangles": degenerate,
        "triangles": total, "drawn_triangles": int(sum(len(g.faces) for _, g in
                                                       (drawn or meshes)))})
    main_floor = float(floor_z) if keep_frame else 0.0
    combined.apply_transform(shift)
    return Scene(objects, meta, floor_z=main_floor, lit=False,
                 storeys=find_storeys(combined, main_floor), render_objects=render_objects)


def _scene_objects(meshes: list[tuple[str, trimesh.Trimesh]], transform: np.ndarray,
                   file_name: str) -> list[SceneObject]:
    """The file's parts as scene objects, moved by ``transform`` (4, 4) into the world."""
    objects = []
    for k, (name, g) in enumerate(meshes):
        color, tex, uv = _visual_parts(g, name)
        m = trimesh.Trimesh(g.vertices, g.faces, process=False)
        m.apply_transform(transform)
        m.visual.vertex_colors = color
        objects.append(SceneObject(f"{k:03d}_{name}", _category(name), m, texture=tex, uv=uv,
                                   source=f"file:{file_name}"))
    return objects


def _decimated(g: trimesh.Trimesh, keep: float) -> trimesh.Trimesh:
    """``g`` decimated to about ``keep`` of its faces (at least 4), its albedo per vertex
    taken from the nearest original vertex (a texture becomes its mean colour)."""
    from scipy.spatial import cKDTree

    target = max(4, int(round(len(g.faces) * keep)))
    if target >= len(g.faces):
        return g
    albedo, texture, uv = _visual_parts(g, "part")
    if texture is not None:
        albedo = _textured_albedo(albedo, texture, uv)
    # triangles that own their vertices (as exported meshes often have them) would collapse
    # one by one into holes: weld coincident vertices first, so that surfaces simplify
    welded = trimesh.Trimesh(g.vertices, g.faces, process=False)
    welded.merge_vertices(merge_tex=True, merge_norm=True)
    small = welded.simplify_quadric_decimation(face_count=target)
    _, idx = cKDTree(np.asarray(g.vertices)).query(np.asarray(small.vertices))
    small.visual = trimesh.visual.ColorVisuals(small, vertex_colors=albedo[idx])
    return small


def _textured_albedo(albedo: np.ndarray, texture: Texture, uv: np.ndarray) -> np.ndarray:
    """(N, 4) uint8: the vertex albedo times the texture sampled at each vertex's UV."""
    img = texture.image[..., :3]
    h, w = img.shape[:2]
    cols = np.clip((np.mod(uv[:, 0], 1.0) * w).astype(int), 0, w - 1)
    rows = np.clip((np.mod(uv[:, 1], 1.0) * h).astype(int), 0, h - 1)
    out = albedo.copy()
    out[:, :3] = (albedo[:, :3].astype(np.float64) * img[rows, cols] / 255.0).astype(np.uint8)
    return out


def _obj_vertex_colors(path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """The ``v x y z r g b`` lines of an OBJ: positions (N, 3) and colours (N, 3) uint8, or
    ``None`` when the file has no vertex colours."""
    rows = [line.split()[1:7] for line in path.read_text(errors="replace").splitlines()
            if line.startswith("v ") and len(line.split()) >= 7]
    if not rows:
        return None
    v = np.asarray(rows, np.float64)
    v = v[np.isfinite(v).all(axis=1)]  # (NaN vertices are dropped from the mesh too)
    if not len(v):
        return None
    rgb = v[:, 3:6] * (255.0 if v[:, 3:6].max() <= 1.0 else 1.0)
    return v[:, :3], np.clip(np.round(rgb), 0, 255).astype(np.uint8)


def _apply_obj_vertex_colors(path: Path, meshes: list[tuple[str, trimesh.Trimesh]]) -> None:
    """Give the untextured parts of an OBJ their ``v x y z r g b`` colours. trimesh drops
    them from any file that also has materials (a furnished apartment: coloured walls,
    textured furniture), so they are matched back to the loaded vertices by position."""
    table = _obj_vertex_colors(path)
    if table is None:
        return
    positions, colors = table
    from scipy.spatial import cKDTree

    tree = cKDTree(positions)
    for _, g in meshes:
        vis = g.visual
        if isinstance(vis, trimesh.visual.texture.TextureVisuals) and vis.uv is not None and \
                getattr(vis.material, "image", None) is not None:
            continue
        dist, idx = tree.query(np.asarray(g.vertices), distance_upper_bound=1e-6)
        if np.isfinite(dist).all():
            rgba = np.full((len(g.vertices), 4), 255, np.uint8)
            rgba[:, :3] = colors[idx]
            g.visual = trimesh.visual.ColorVisuals(g, vertex_colors=rgba)


def _clean_parts(meshes: list[tuple[str, trimesh.Trimesh]]
                 ) -> tuple[list[tuple[str, trimesh.Trimesh]], int, int]:
    """The parts without their triangles that touch a NaN or infinite vertex (trimesh drops
    those from PLY and OBJ files on loading, not from glTF / GLB) or have zero area
    (collinear or repeated vertices: no surface to see or to bump into, but the maps would
    draw their outline as a wall); parts left empty are dropped. Returns the parts and the
    number of triangles dropped for each reason (non-finite, zero area)."""
    out, nonfinite, degenerate = [], 0, 0
    for name, g in meshes:
        v = np.asarray(g.vertices)
        finite = np.isfinite(v).all(axis=1)[g.faces].all(axis=1)
        tri = np.where(finite[:, None, None], v[g.faces], 0.0)
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                    axis=1)
        keep = finite & (area > ZERO_AREA_M2)
        nonfinite += int((~finite).sum())
        degenerate += int((finite & ~keep).sum())
        if not keep.all():
            g = g.copy()
            g.update_faces(keep)
            g.remove_unreferenced_vertices()
        if len(g.faces):
            out.append((name, g))
    return out, nonfinite, degenerate


def _check_extent(mesh: trimesh.Trimesh, path: Path) -> None:
    """:class:`SceneFileError` for a scene wider than :data:`MAX_EXTENT_M` (its maps would
    not fit in memory: 0.025 m layout cells)."""
    w, d = (mesh.bounds[1, :2] - mesh.bounds[0, :2]).tolist()
    if max(w, d) > MAX_EXTENT_M:
        raise SceneFileError(
            f"scene file {str(path)!r} spans {w:.0f} m x {d:.0f} m (up axis applied): more than "
            f"{MAX_EXTENT_M:.0f} m, which no building needs and whose maps would not fit in "
            f"memory. If the file is in centimetres or millimetres, rescale it "
            f"(load_scene_file(path, scale=0.01 or 0.001)); if it is a site, crop it to the "
            f"building")


def _world_geometry(loaded: trimesh.Scene) -> list[tuple[str, trimesh.Trimesh]]:
    """Every geometry instance of a trimesh scene, transformed into the file's frame."""
    out = []
    for node in loaded.graph.nodes_geometry:
        transform, geom_name = loaded.graph[node]
        g = loaded.geometry[geom_name]
        if not isinstance(g, trimesh.Trimesh):
            continue
        g = g.copy()
        g.apply_transform(transform)
        out.append((str(node), g))
    return out
