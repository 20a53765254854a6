"""Headless rendering with pyrender: RGB (uint8) and depth (float32 metres) from a pinhole
camera at an agent pose.

One OpenGL context (a pyrender ``OffscreenRenderer``) serves the whole process: it is made
on first use, resized as needed, reused across frames and scenes, and released at exit.
Deleting one ``OffscreenRenderer`` while another lives breaks the other under EGL, so this
module never makes two. ``PYOPENGL_PLATFORM`` defaults to ``egl`` (Mesa llvmpipe on a CPU).

Lighting is baked into vertex colours (:mod:`pointnav_env.scenes.lighting`) and drawn with
flat shading: on llvmpipe this is about 3x faster than pyrender's lit shader. Frames are drawn
by :mod:`pointnav_env.gl_flat` (the same pixels as pyrender's loop, with less work a frame);
``Renderer(engine="pyrender")`` keeps pyrender's loop as the reference and for multisampling.
"""

from __future__ import annotations

import atexit
import math
import os
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

from pointnav_env.conventions import CAMERA_HEIGHT, HFOV_DEG, MAX_DEPTH
from pointnav_env.scenes.lighting import baked_colors
from pointnav_env.scenes.scene import Scene

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

GL_HELP = (
    "no OpenGL backend could be started for headless rendering. Install Mesa's EGL "
    "(Debian/Ubuntu: `apt-get install -y libegl1 libegl-mesa0 libgl1 libgles2`) and keep "
    "PYOPENGL_PLATFORM=egl (the default here), or install OSMesa (`apt-get install -y "
    "libosmesa6`) and set PYOPENGL_PLATFORM=osmesa before Python starts.")


class RenderError(RuntimeError):
    """Rendering could not start; the message says what to install or set."""


def _sorted_mesh_nodes(self, scene) -> list:
    """Opaque meshes nearest first (early depth rejection), then transparent ones farthest
    first; ties broken by node name, so that the draw order -- and so the winner between
    coincident faces -- is the same in every process and every run. pyrender's own sort
    leaves ties in set order, which made two identical scenes render differently."""
    cam = scene.get_pose(scene.main_camera_node)[:3, 3]

    def dist(n) -> float:
        c = getattr(n, "_indopointnav_center", None)
        return float(np.linalg.norm((scene.get_pose(n)[:3, 3] if c is None else c) - cam))

    solid = [n for n in scene.mesh_nodes if not n.mesh.is_transparent]
    trans = [n for n in scene.mesh_nodes if n.mesh.is_transparent]
    solid.sort(key=lambda n: (dist(n), n.name or ""))
    trans.sort(key=lambda n: (-dist(n), n.name or ""))
    return solid + trans


def _patch_pyrender() -> None:
    """Two changes to pyrender's renderer, made once per process:

    * the offscreen framebuffer uses ``_SharedGL.samples`` MSAA samples instead of a fixed
      4: without multisampling llvmpipe renders about 1.5x (128 px) to 2x (512 px) faster
      (``experiments/bench_world.py``);
    * a deterministic draw order (:func:`_sorted_mesh_nodes`)."""
    import pyrender.renderer as pr_renderer
    from OpenGL import GL

    if getattr(pr_renderer, "_indopointnav_patched", False):
        return

    def storage(target, _samples, fmt, width, height):
        return GL.glRenderbufferStorageMultisample(target, _SharedGL.samples, fmt, width,
                                                   height)

    pr_renderer.glRenderbufferStorageMultisample = storage
    pr_renderer.Renderer._sorted_mesh_nodes = _sorted_mesh_nodes
    pr_renderer._indopointnav_patched = True


class _SharedGL:
    """The process's single offscreen renderer and its framebuffer settings."""

    renderer: Any = None
    size: tuple[int, int] = (0, 0)
    samples: int = 0
    forked_with_gl: bool = False
    generation: int = 0  # bumped with each new context: uploads from an older one are void
    _programs: Any = None
    _targets: dict[tuple[int, int], Any] = {}

    @classmethod
    def flat_programs(cls) -> Any:
        """The flat engine's shader programs in the current context."""
        if cls._programs is None:
            from pointnav_env.gl_flat import FlatPrograms

            cls._programs = FlatPrograms()
        return cls._programs

    @classmethod
    def flat_target(cls, width: int, height: int) -> Any:
        """The flat engine's framebuffer of this size in the current context."""
        if (width, height) not in cls._targets:
            from pointnav_env.gl_flat import Target

            cls._targets[(width, height)] = Target(width, height)
        return cls._targets[(width, height)]

    @classmethod
    def get(cls, width: int, height: int, samples: int = 0) -> Any:
        if cls.renderer is not None and samples != cls.samples:
            cls.samples = samples
            cls.renderer._renderer._delete_main_framebuffer()  # rebuilt on the next frame
        cls.samples = samples
        if cls.renderer is None:
            if cls.forked_with_gl:
                raise RenderError(FORK_HELP)
            try:
                import pyrender  # (imported lazily: no GL at import time)
                _patch_pyrender()
                cls.renderer = pyrender.OffscreenRenderer(width, height)
            except Exception as e:  # pragma: no cover - depends on the machine
                raise RenderError(f"{GL_HELP} (platform "
                                  f"{os.environ.get('PYOPENGL_PLATFORM')!r}: {e})") from e
            cls.size = (width, height)
            cls.generation += 1
            atexit.register(cls.release)
        elif cls.size != (width, height):
            cls.renderer.viewport_width, cls.renderer.viewport_height = width, height
            cls.size = (width, height)
        return cls.renderer

    @classmethod
    def release(cls) -> None:
        if cls.renderer is not None:
            try:
                cls.renderer._platform.make_current()
                if cls._programs is not None:
                    cls._programs.delete()
                for t in cls._targets.values():
                    t.delete()
                cls.renderer.delete()
            finally:
                cls.renderer, cls._programs, cls._targets = None, None, {}


FORK_HELP = (
    "this process was forked from one that had already started OpenGL, and Mesa cannot "
    "start a new context after such a fork (it hangs). Start worker processes with "
    "'spawn' or 'forkserver', e.g. gymnasium.vector.AsyncVectorEnv(env_fns, "
    "context='spawn') with picklable env_fns (functools.partial(gymnasium.make, ...)), or "
    "create the workers before the parent renders anything.")


def _forget_gl_after_fork() -> None:
    """A forked child must not touch its parent's GL context; if there was one, refuse to
    start GL in the child (with a clear error) rather than hang."""
    _SharedGL.forked_with_gl = _SharedGL.renderer is not None or _SharedGL.forked_with_gl
    _SharedGL.renderer, _SharedGL.size = None, (0, 0)
    _SharedGL._programs, _SharedGL._targets = None, {}


os.register_at_fork(after_in_child=_forget_gl_after_fork)


def camera_pose_matrix(x: float, y: float, yaw: float, height: float,
                       pitch: float = 0.0) -> np.ndarray:
    """4 x 4 camera-to-world matrix in OpenGL convention (camera looks along its -Z, +Y up)
    for a camera at (x, y, height) heading ``yaw`` (rad, CCW from +X), tilted up by
    ``pitch`` (rad)."""
    fwd = np.array([math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch),
                    math.sin(pitch)])
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    up = np.cross(right, fwd)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, up, -fwd, (x, y, height)
    return m


def _chunk_key(obj) -> tuple[str, int]:
    return (obj.room or "", id(obj.texture) if obj.texture is not None else 0)


@dataclass
class ChunkData:
    """One drawable chunk: the scene's objects of one (room, texture), merged.

    ``positions`` (N, 3) float32 world metres, ``colors`` (N, 4) float32 baked RGBA in [0, 1],
    ``faces`` (F, 3) int64, ``uv`` (N, 2) float32 or None, ``texture`` the key of its image
    in the chunk list's texture table (0: untextured), ``box`` (2, 2) top-down [[x, y] min,
    max], ``center`` (3,) the bounding box's centre (for the draw order); per merged object
    ("part"), its faces ``part_faces`` (K, 2) [first, end) and top-down box ``part_boxes``
    (K, 2, 2), so that the flat engine can skip the parts outside the view."""

    name: str
    positions: np.ndarray
    colors: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    texture: int
    box: np.ndarray
    center: np.ndarray
    transparent: bool
    part_faces: np.ndarray
    part_boxes: np.ndarray


def scene_chunks(scene: Scene) -> tuple[list[ChunkData], dict[int, np.ndarray]]:
    """The scene's geometry merged into one chunk per (room, texture), so that chunks
    outside the view frustum can be skipped per frame, with lighting baked into the vertex
    colours; and the texture table {key: (H, W, 3) uint8 image}."""
    from pyrender.utils import format_color_array

    colors = baked_colors(scene)
    groups: dict[tuple[str, int], list[int]] = {}
    for i, obj in enumerate(scene.objects):
        groups.setdefault(_chunk_key(obj), []).append(i)
    textures: dict[int, np.ndarray] = {}
    chunks = []
    for (_, tex_id), idx in groups.items():
        objs = [scene.objects[i] for i in idx]
        pos = np.concatenate([np.asarray(o.mesh.vertices, np.float32) for o in objs])
        offsets = np.cumsum([0] + [len(o.mesh.vertices) for o in objs])
        faces = np.concatenate([np.asarray(o.mesh.faces, np.int64) + offsets[k]
                                for k, o in enumerate(objs)])
        if tex_id and tex_id not in textures:
            textures[tex_id] = np.ascontiguousarray(objs[0].texture.image[..., :3])
        uv = (np.concatenate([np.asarray(o.uv, np.float32) for o in objs]) if tex_id
              else None)
        rgba = format_color_array(np.concatenate([colors[i] for i in idx]),
                                  shape=(len(pos), 4))  # as pyrender stores COLOR_0
        ends = np.cumsum([len(o.mesh.faces) for o in objs])
        part_boxes = np.array([[np.asarray(o.mesh.vertices)[:, :2].min(0),
                                np.asarray(o.mesh.vertices)[:, :2].max(0)] for o in objs])
        chunks.append(ChunkData(
            f"chunk_{len(chunks):04d}", pos, rgba, faces, uv, tex_id,
            np.stack([pos[:, :2].min(0), pos[:, :2].max(0)]),
            0.5 * (pos.min(0) + pos.max(0)).astype(np.float64),
            bool(np.any(rgba[:, 3] != 1.0)),
            np.stack([ends - [len(o.mesh.faces) for o in objs], ends], 1), part_boxes))
    return chunks, textures


def visible_ranges(part_faces: np.ndarray, shown: np.ndarray) -> list[tuple[int, int]]:
    """Runs of consecutive shown parts as [first face, end face) ranges, in face order."""
    out: list[tuple[int, int]] = []
    for (a, b), s in zip(part_faces.tolist(), shown.tolist(), strict=True):
        if not s or a == b:
            continue
        if out and out[-1][1] == a:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def draw_order(chunks: list[ChunkData], show: np.ndarray, cam: np.ndarray) -> list[int]:
    """Indices of the shown chunks in pyrender's draw order (:func:`_sorted_mesh_nodes`):
    opaque nearest first, then transparent farthest first, ties by name."""
    keyed = [(c.transparent, float(np.linalg.norm(c.center - cam)), c.name, i)
             for i, c in enumerate(chunks) if show[i]]
    solid = sorted((k for k in keyed if not k[0]), key=lambda k: (k[1], k[2]))
    trans = sorted((k for k in keyed if k[0]), key=lambda k: (-k[1], k[2]))
    return [k[3] for k in solid + trans]


def _build_pyrender_scene(chunks: list[ChunkData], textures: dict[int, np.ndarray]
                          ) -> tuple[Any, list[Any]]:
    """A pyrender scene of the chunks (one node each, flat materials) and its nodes."""
    import pyrender

    materials: dict[int, Any] = {}
    pr = pyrender.Scene(bg_color=np.array([0.0, 0.0, 0.0, 1.0]), ambient_light=np.ones(3))
    nodes = []
    for c in chunks:
        if c.texture not in materials:
            tex = (pyrender.Texture(source=textures[c.texture], source_channels="RGB")
                   if c.texture else None)
            materials[c.texture] = pyrender.MetallicRoughnessMaterial(
                baseColorTexture=tex, baseColorFactor=np.ones(4), doubleSided=True)
        kwargs: dict[str, Any] = {} if c.uv is None else {"texcoord_0": c.uv}
        prim = pyrender.Primitive(positions=c.positions, indices=c.faces, color_0=c.colors,
                                  material=materials[c.texture], **kwargs)
        node = pr.add(pyrender.Mesh([prim]), name=c.name)
        node._indopointnav_center = c.center
        nodes.append(node)
    return pr, nodes


def _in_view(boxes: np.ndarray, x: float, y: float, yaw: float, half_fov: float) -> np.ndarray:
    """Which top-down boxes (K, 2, 2) may intersect the horizontal view wedge of a camera
    at (x, y) heading ``yaw`` with half-angle ``half_fov`` < 90 deg (conservative: a box is
    hidden only when all its corners lie outside one of the wedge's two edges)."""
    lo, hi = boxes[:, 0], boxes[:, 1]
    corners = np.stack([lo, np.stack([hi[:, 0], lo[:, 1]], 1), hi,
                        np.stack([lo[:, 0], hi[:, 1]], 1)], 1) - np.array([x, y])
    inside = (lo[:, 0] <= x) & (x <= hi[:, 0]) & (lo[:, 1] <= y) & (y <= hi[:, 1])
    a, b = yaw + half_fov, yaw - half_fov
    n_left = np.array([-math.sin(a), math.cos(a)])  # outward normal of the left edge
    n_right = np.array([math.sin(b), -math.cos(b)])  # outward normal of the right edge
    within_left = (corners @ n_left <= 1e-6).any(axis=1)
    within_right = (corners @ n_right <= 1e-6).any(axis=1)
    return inside | (within_left & within_right)


_OPEN_RENDERERS: weakref.WeakSet = weakref.WeakSet()  # Renderers not yet closed
ENGINES = ("flat", "pyrender")


def gl_resources() -> dict[str, int]:
    """What this process holds in OpenGL now: ``contexts`` (0 or 1, the shared offscreen
    renderer), ``renderers_open`` (:class:`Renderer` objects alive and not closed), and the
    meshes and textures resident in the context (``gl_meshes``, ``gl_textures``: pyrender's,
    which it frees at the next frame after their scene is no longer drawn, plus the flat
    engine's, freed when their renderer changes scene or closes). For leak checks
    (``experiments.soak``)."""
    gl = _SharedGL.renderer
    inner = getattr(gl, "_renderer", None)
    flat = [r._flat for r in list(_OPEN_RENDERERS) if r._flat is not None]
    return {"contexts": int(gl is not None), "renderers_open": len(_OPEN_RENDERERS),
            "gl_meshes": len(getattr(inner, "_meshes", ())) + sum(len(f.chunks) for f in flat),
            "gl_textures": len(getattr(inner, "_mesh_textures", ()))
            + sum(len(f.textures) for f in flat)}


class _FlatUpload:
    """A scene's chunks uploaded for the flat engine (:mod:`pointnav_env.gl_flat`)."""

    def __init__(self, chunks: list[ChunkData], textures: dict[int, np.ndarray]) -> None:
        from pointnav_env import gl_flat

        self.textures = {k: gl_flat.upload_texture(img) for k, img in textures.items()}
        self.chunks = [gl_flat.upload_chunk(c.positions, c.colors, c.faces, c.uv,
                                            self.textures.get(c.texture, 0)) for c in chunks]
        self.generation = _SharedGL.generation

    def delete(self) -> None:
        from pointnav_env import gl_flat

        if _SharedGL.renderer is not None and self.generation == _SharedGL.generation:
            gl_flat.delete_chunks(self.chunks, list(self.textures.values()))
        self.chunks, self.textures = [], {}


class Renderer:
    """Renders one :class:`Scene` (switch with :meth:`set_scene`) from agent poses.

    Args:
        width, height: image size in pixels.
        hfov_deg: horizontal field of view in degrees (90 by default, as Habitat).
        camera_height: camera height above the scene's floor, metres.
        znear, zfar: clipping distances, metres; depth beyond ``zfar`` reads 0.
        antialias: 4x multisampling (pyrender engine only).
        engine: ``flat`` (default: :mod:`pointnav_env.gl_flat`, the same pixels as pyrender's
            flat shading, 2-3x faster on llvmpipe) or ``pyrender`` (its own render loop; the
            reference, and the engine for ``antialias``).

    The GL context is created on the first :meth:`render`, not at construction.
    """

    def __init__(self, width: int = 128, height: int = 128, hfov_deg: float = HFOV_DEG,
                 camera_height: float = CAMERA_HEIGHT, znear: float = 0.02,
                 zfar: float = MAX_DEPTH, scene: Scene | None = None,
                 antialias: bool = False, engine: str = "flat") -> None:
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got {width} x {height}")
        if not 1.0 <= hfov_deg <= 170.0:
            raise ValueError(f"hfov_deg must be in [1, 170], got {hfov_deg}")
        if engine not in ENGINES:
            raise ValueError(f"unknown render engine {engine!r}; valid: {', '.join(ENGINES)}")
        if antialias and engine == "flat":
            engine = "pyrender"  # multisampling is pyrender's framebuffer
        self.width, self.height = int(width), int(height)
        self.hfov = math.radians(hfov_deg)
        self.camera_height = float(camera_height)
        self.znear, self.zfar = znear, zfar
        self.antialias = bool(antialias)
        self.engine = engine
        self._scene: Scene | None = None
        self._drop_upload()
        self._closed = False
        _OPEN_RENDERERS.add(self)
        if scene is not None:
            self.set_scene(scene)

    @property
    def intrinsics(self) -> np.ndarray:
        """3 x 3 pinhole matrix K in pixels (principal point at the image centre)."""
        f = (self.width / 2) / math.tan(self.hfov / 2)
        return np.array([[f, 0, self.width / 2], [0, f, self.height / 2], [0, 0, 1.0]])

    def set_scene(self, scene: Scene) -> None:
        """Use ``scene`` from now on (its geometry is uploaded on the next render)."""
        if scene is not self._scene:
            self._release_flat()
            self._scene = scene
            self._drop_upload()

    def _drop_upload(self) -> None:
        self._pr: Any = None
        self._cam_node: Any = None
        self._nodes: list[Any] = []
        self._chunks: list[ChunkData] = []
        self._chunk_boxes = np.zeros((0, 2, 2))
        self._flat: _FlatUpload | None = None

    def _release_flat(self) -> None:
        if getattr(self, "_flat", None) is not None:
            self._flat.delete()
            self._flat = None

    def _camera(self) -> Any:
        import pyrender

        yfov = 2 * math.atan(math.tan(self.hfov / 2) * self.height / self.width)
        return pyrender.PerspectiveCamera(yfov=yfov, znear=self.znear, zfar=self.zfar,
                                          aspectRatio=self.width / self.height)

    def _prepare(self) -> None:
        if self._closed:
            raise RuntimeError("this Renderer is closed; make a new one")
        if self._scene is None:
            raise RuntimeError("no scene set; call set_scene(scene) first")
        if not self._chunks:
            self._chunks, self._textures = scene_chunks(self._scene.drawn())
            self._chunk_boxes = np.array([c.box for c in self._chunks]).reshape(-1, 2, 2)
            self._part_boxes = np.concatenate([c.part_boxes for c in self._chunks]
                                              ).reshape(-1, 2, 2)
            self._part_chunk = np.repeat(np.arange(len(self._chunks)),
                                         [len(c.part_faces) for c in self._chunks])
            self._part_start = np.cumsum([0] + [len(c.part_faces) for c in self._chunks])
            self._cam = self._camera()
        if self.engine == "pyrender" and self._pr is None:
            self._pr, self._nodes = _build_pyrender_scene(self._chunks, self._textures)
            self._cam_node = self._pr.add(self._cam, pose=np.eye(4))

    def _half_fov(self, pitch: float) -> float | None:
        """Half-angle (rad, with a 0.05 margin) of the top-down wedge that holds everything
        the camera can see at this pitch; None when it is too wide to cull with."""
        vfov_tan = math.tan(self.hfov / 2) * self.height / self.width
        denom = math.cos(abs(pitch)) - vfov_tan * math.sin(abs(pitch))
        if denom <= 0.1:
            return None
        half = math.atan(math.tan(self.hfov / 2) / denom) + 0.05
        return half if half < math.pi / 2 - 0.05 else None

    def _visible(self, boxes: np.ndarray, x: float, y: float, yaw: float, pitch: float
                 ) -> np.ndarray:
        half_fov = self._half_fov(pitch)
        if half_fov is None:
            return np.ones(len(boxes), bool)
        return _in_view(boxes, x, y, yaw, half_fov)

    def render(self, x: float, y: float, yaw: float, *, pitch: float = 0.0,
               height: float | None = None, floor_z: float | None = None,
               with_depth: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """RGB (H, W, 3) uint8 and depth (H, W) float32 metres (z-depth along the optical
        axis, 0 where nothing is hit; None when ``with_depth`` is False and the engine can
        skip it) from the camera of an agent at (x, y) heading ``yaw``.

        ``height`` overrides the camera height above the floor (metres); ``floor_z`` the
        floor's height (metres; default the scene's main floor; a storey's floor in a
        multi-storey scene)."""
        self._prepare()
        floor = self._scene.floor_z if floor_z is None else floor_z
        z = floor + (self.camera_height if height is None else height)
        pose = camera_pose_matrix(x, y, yaw, z, pitch)
        show = self._visible(self._chunk_boxes, x, y, yaw, pitch)
        gl = _SharedGL.get(self.width, self.height, 4 if self.antialias else 0)
        if self.engine == "pyrender":
            return self._render_pyrender(gl, pose, show)
        parts = self._visible(self._part_boxes, x, y, yaw, pitch) & show[self._part_chunk]
        return self._render_flat(gl, pose, show, parts, with_depth)

    def _render_pyrender(self, gl: Any, pose: np.ndarray, show: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
        import pyrender

        self._pr.set_pose(self._cam_node, pose)
        for node, s in zip(self._nodes, show, strict=True):
            node.mesh.is_visible = bool(s)
        flags = pyrender.RenderFlags.FLAT | pyrender.RenderFlags.SKIP_CULL_FACES
        color, depth = gl.render(self._pr, flags=flags)
        return np.ascontiguousarray(color[..., :3]), depth.astype(np.float32, copy=False)

    def _render_flat(self, gl: Any, pose: np.ndarray, show: np.ndarray, parts: np.ndarray,
                     with_depth: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Draws the shown chunks in pyrender's order, each only over its parts in view
        (triangles wholly outside the view make no fragments, so the pixels are the same)."""
        from pointnav_env import gl_flat

        gl._platform.make_current()
        if self._flat is None or self._flat.generation != _SharedGL.generation:
            self._flat = _FlatUpload(self._chunks, self._textures)
        draws = []
        for i in draw_order(self._chunks, show, pose[:3, 3]):
            a, b = self._part_start[i], self._part_start[i + 1]
            ranges = visible_ranges(self._chunks[i].part_faces, parts[a:b])
            if ranges:
                draws.append((self._flat.chunks[i], ranges))
        P = self._cam.get_projection_matrix(width=self.width, height=self.height)
        return gl_flat.draw(_SharedGL.flat_programs(), _SharedGL.flat_target(self.width,
                                                                             self.height),
                            draws, np.linalg.inv(pose), P, self.znear, self.zfar, with_depth)

    def close(self) -> None:
        """Drop this renderer's scene and free its uploads. Safe to call twice; the shared
        GL context lives on until the process exits (see the module docstring)."""
        self._release_flat()
        self._scene = None
        self._drop_upload()
        self._closed = True
        _OPEN_RENDERERS.discard(self)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for k in ("_pr", "_cam_node", "_flat"):  # GL objects
            state[k] = None
        state["_nodes"], state["_chunks"], state["_textures"] = [], [], {}
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if not self._closed:
            _OPEN_RENDERERS.add(self)
