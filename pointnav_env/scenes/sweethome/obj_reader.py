"""Reading a catalog model's OBJ straight from its library zip (MTL and textures too): all
parts concatenated, an albedo per vertex (texture sampled at the vertex UVs, else the
diffuse colour)."""

from __future__ import annotations

import io
import posixpath
import warnings
import zipfile

import numpy as np
import trimesh
from PIL import Image

from pointnav_env.scenes.sweethome.entries import ModelLoadError

TEXTURE_SAMPLE_SIZE = 32  # px, longest side of the filtered texture that is sampled


# --- reading the OBJ out of the zip ---------------------------------------------------

class _ZipFolderResolver(trimesh.resolvers.Resolver):
    """Resolves an OBJ's MTL and textures inside its zip folder: by relative path, else by
    file name (MTLs often name textures by absolute paths of the author's disk), ignoring
    case."""

    def __init__(self, zf: zipfile.ZipFile, folder: str):
        self.zf, self.folder = zf, folder.strip("/")
        prefix = self.folder + "/" if self.folder else ""
        self.index: dict[str, str] = {}
        for n in zf.namelist():
            if n.startswith(prefix) and not n.endswith("/"):
                self.index[n[len(prefix):].lower()] = n
        for n in list(self.index.values()):
            self.index.setdefault(posixpath.basename(n).lower(), n)

    def get(self, name):
        if isinstance(name, bytes):
            name = name.decode("utf-8", "replace")
        key = str(name).replace("\\", "/").strip().lower().removeprefix("./")
        hit = self.index.get(key) or self.index.get(posixpath.basename(key))
        if hit is None:
            raise KeyError(f"{name!r} not in {self.folder}/")
        return self.zf.read(hit)

    def write(self, name, data):
        raise NotImplementedError("the catalog is read-only")

    def namespaced(self, namespace):
        return _ZipFolderResolver(self.zf, posixpath.join(self.folder, namespace))

    def keys(self):
        return list(self.index)


def _sample_texture(image: Image.Image, uv: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colours of a box-filtered copy of ``image`` at UVs (N, 2) (wrapping;
    v = 0 is the image's bottom row)."""
    img = image.convert("RGB")
    w, h = img.size
    scale = TEXTURE_SAMPLE_SIZE / max(w, h)
    if scale < 1.0:
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        img = img.resize(size, Image.Resampling.BOX)
    arr = np.asarray(img)
    uv = np.nan_to_num(np.asarray(uv, dtype=np.float64))
    frac = uv - np.floor(uv)
    frac[(frac == 0) & (uv > 0)] = 1.0 - 1e-9  # u = 1 is the last texel, not the first
    rows = np.clip(((1.0 - frac[:, 1]) * arr.shape[0]).astype(int), 0, arr.shape[0] - 1)
    cols = np.clip((frac[:, 0] * arr.shape[1]).astype(int), 0, arr.shape[1] - 1)
    return arr[rows, cols]


def _part_colors(mesh: trimesh.Trimesh) -> np.ndarray:
    """(N, 4) uint8 albedo per vertex of one OBJ part."""
    n = len(mesh.vertices)
    vis = mesh.visual
    material = getattr(vis, "material", None)
    if material is None:
        if getattr(vis, "kind", None) in ("vertex", "face"):
            colors = vis.vertex_colors  # type: ignore[union-attr]
            return np.asarray(colors, dtype=np.uint8).copy()
        return np.full((n, 4), 200, dtype=np.uint8)
    image, uv = getattr(material, "image", None), getattr(vis, "uv", None)
    if image is not None and uv is not None and len(uv) == n:
        # the texture alone, not times Kd: Sweet Home 3D draws it so (its icons match
        # the texture's colour even where Kd is a dark brown)
        rgb = _sample_texture(image, uv).astype(np.float64)
    else:
        diffuse = getattr(material, "diffuse", None)
        if diffuse is None:
            diffuse = getattr(material, "main_color", (200, 200, 200, 255))
        rgb = np.broadcast_to(np.asarray(diffuse, dtype=np.float64).ravel()[:3], (n, 3))
    out = np.full((n, 4), 255, dtype=np.uint8)
    out[:, :3] = np.clip(np.rint(rgb), 0, 255)
    return out


def _read_obj(zf: zipfile.ZipFile, path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All parts of an OBJ in the zip, concatenated: vertices (N, 3) float64 in the OBJ's
    frame (Y up, the file's unit), faces (M, 3) int64, colours (N, 4) uint8."""
    try:
        data = zf.read(path)
    except KeyError as e:
        raise ModelLoadError(f"no {path!r} in {zf.filename}") from e
    resolver = _ZipFolderResolver(zf, posixpath.dirname(path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        scene = trimesh.load(io.BytesIO(data), file_type="obj", resolver=resolver,
                             force="scene", process=False)
    if not isinstance(scene, trimesh.Scene):
        raise ModelLoadError(f"{path!r} did not load as a scene of parts")
    verts, faces, colors, offset = [], [], [], 0
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        part = scene.geometry[name]
        if not isinstance(part, trimesh.Trimesh) or len(part.faces) == 0:
            continue
        verts.append(trimesh.transform_points(part.vertices, transform))
        faces.append(np.asarray(part.faces, dtype=np.int64) + offset)
        colors.append(_part_colors(part))
        offset += len(part.vertices)
    if not faces:
        raise ModelLoadError(f"{path!r} has no triangles")
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(colors)
