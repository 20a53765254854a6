"""Headless rendering with pyrender: RGB (uint8) and depth (float32 metres) from a pinhole
camera at an agent pose.

One OpenGL context (a pyrender ``OffscreenRenderer``) serves the whole process: it is made
on first use, resized as needed, reused across frames and scenes, and released at exit.
Deleting one ``OffscreenRenderer`` while another lives breaks the other under EGL, so this
module never makes two. ``PYOPENGL_PLATFORM`` defaults to ``egl`` (Mesa llvmpipe on a CPU).

Lighting is baked into vertex colours (:mod:`pointnav_env.scenes.lighting`) and drawn with
flat shading: on llvmpipe this is about 3x faster than pyrender's lit shader.
"""

from __future__ import annotations

import atexit
import math
import os
import weakref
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
            atexit.register(cls.release)
        elif cls.size != (width, height):
            cls.renderer.viewport_width, cls.renderer.viewport_height = width, height
            cls.size = (width, height)
        return cls.renderer

    @classmethod
    def release(cls) -> None:
        if cls.renderer is not None:
            try:
                cls.renderer.delete()
            finally:
                cls.renderer = None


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


def _build_pyrender_scene(scene: Scene) -> tuple[Any, list[tuple[Any, np.ndarray]]]:
    """Upload-ready pyrender scene with baked lighting in the vertex colours.

    Geometry is merged into one mesh per (room, texture) chunk, so that chunks outside the
    view frustum can be hidden per frame. Returns the scene and, per chunk, its node and
    top-down bounding box (2, 2) [[x, y] min, max]."""
    import pyrender

    colors = baked_colors(scene)
    groups: dict[tuple[str, int], list[int]] = {}
    for i, obj in enumerate(scene.objects):
        groups.setdefault(_chunk_key(obj), []).append(i)
    materials: dict[int, Any] = {}
    pr = pyrender.Scene(bg_color=np.array([0.0, 0.0, 0.0, 1.0]), ambient_light=np.ones(3))
    chunks = []
    for (_, tex_id), idx in groups.items():
        pos = np.concatenate([np.asarray(scene.objects[i].mesh.vertices, np.float32) for i in idx])
        offsets = np.cumsum([0] + [len(scene.objects[i].mesh.vertices) for i in idx])
        faces = np.concatenate([np.asarray(scene.objects[i].mesh.faces, np.int64) + offsets[k]
                                for k, i in enumerate(idx)])
        kwargs: dict[str, Any] = {}
        if tex_id not in materials:
            if tex_id:
                img = np.ascontiguousarray(scene.objects[idx[0]].texture.image[..., :3])
                tex = pyrender.Texture(source=img, source_channels="RGB")
                materials[tex_id] = pyrender.MetallicRoughnessMaterial(
                    baseColorTexture=tex, baseColorFactor=np.ones(4), doubleSided=True)
            else:
                materials[tex_id] = pyrender.MetallicRoughnessMaterial(
                    baseColorFactor=np.ones(4), doubleSided=True)
        if tex_id:
            kwargs["texcoord_0"] = np.concatenate(
                [np.asarray(scene.objects[i].uv, np.float32) for i in idx])
        prim = pyrender.Primitive(positions=pos, indices=faces,
                                  color_0=np.concatenate([colors[i] for i in idx]),
                                  material=materials[tex_id], **kwargs)
        node = pr.add(pyrender.Mesh([prim]), name=f"chunk_{len(chunks):04d}")
        node._indopointnav_center = 0.5 * (pos.min(0) + pos.max(0)).astype(np.float64)
        chunks.append((node, np.stack([pos[:, :2].min(0), pos[:, :2].max(0)])))
    return pr, chunks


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


def gl_resources() -> dict[str, int]:
    """What this process holds in OpenGL now: ``contexts`` (0 or 1, the shared offscreen
    renderer), ``renderers_open`` (:class:`Renderer` objects alive and not closed), and the
    meshes and textures resident in the context (``gl_meshes``, ``gl_textures``; pyrender
    frees those of a scene no longer drawn at the next frame). For leak checks
    (``experiments.soak``)."""
    gl = _SharedGL.renderer
    inner = getattr(gl, "_renderer", None)
    return {"contexts": int(gl is not None), "renderers_open": len(_OPEN_RENDERERS),
            "gl_meshes": len(getattr(inner, "_meshes", ())),
            "gl_textures": len(getattr(inner, "_mesh_textures", ()))}


class Renderer:
    """Renders one :class:`Scene` (switch with :meth:`set_scene`) from agent poses.

    Args:
        width, height: image size in pixels.
        hfov_deg: horizontal field of view in degrees (90 by default, as Habitat).
        camera_height: camera height above the scene's floor, metres.
        znear, zfar: clipping distances, metres; depth beyond ``zfar`` reads 0.

    The GL context is created on the first :meth:`render`, not at construction.
    """

    def __init__(self, width: int = 128, height: int = 128, hfov_deg: float = HFOV_DEG,
                 camera_height: float = CAMERA_HEIGHT, znear: float = 0.02,
                 zfar: float = MAX_DEPTH, scene: Scene | None = None,
                 antialias: bool = False) -> None:
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got {width} x {height}")
        if not 1.0 <= hfov_deg <= 170.0:
            raise ValueError(f"hfov_deg must be in [1, 170], got {hfov_deg}")
        self.width, self.height = int(width), int(height)
        self.hfov = math.radians(hfov_deg)
        self.camera_height = float(camera_height)
        self.znear, self.zfar = znear, zfar
        self.antialias = bool(antialias)
        self._scene: Scene | None = None
        self._pr: Any = None
        self._cam_node: Any = None
        self._chunks: list[tuple[Any, np.ndarray]] = []
        self._chunk_boxes = np.zeros((0, 2, 2))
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
            self._scene, self._pr, self._cam_node, self._chunks = scene, None, None, []

    def _prepare(self) -> Any:
        import pyrender

        if self._closed:
            raise RuntimeError("this Renderer is closed; make a new one")
        if self._scene is None:
            raise RuntimeError("no scene set; call set_scene(scene) first")
        if self._pr is None:
            self._pr, self._chunks = _build_pyrender_scene(self._scene.drawn())
            self._chunk_boxes = np.array([b for _, b in self._chunks])
            yfov = 2 * math.atan(math.tan(self.hfov / 2) * self.height / self.width)
            cam = pyrender.PerspectiveCamera(yfov=yfov, znear=self.znear, zfar=self.zfar,
                                             aspectRatio=self.width / self.height)
            self._cam_node = self._pr.add(cam, pose=np.eye(4))
        return self._pr

    def render(self, x: float, y: float, yaw: float, *, pitch: float = 0.0,
               height: float | None = None, floor_z: float | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8 and depth (H, W) float32 metres (z-depth along the optical
        axis, 0 where nothing is hit) from the camera of an agent at (x, y) heading ``yaw``.

        ``height`` overrides the camera height above the floor (metres); ``floor_z`` the
        floor's height (metres; default the scene's main floor; a storey's floor in a
        multi-storey scene)."""
        import pyrender

        pr = self._prepare()
        floor = self._scene.floor_z if floor_z is None else floor_z
        z = floor + (self.camera_height if height is None else height)
        pr.set_pose(self._cam_node, camera_pose_matrix(x, y, yaw, z, pitch))
        half_fov = self.hfov / 2 + 0.05
        if abs(pitch) < 0.3 and half_fov < math.pi / 2 - 0.05:
            show = _in_view(self._chunk_boxes, x, y, yaw, half_fov)
        else:
            show = np.ones(len(self._chunks), bool)
        for (node, _), s in zip(self._chunks, show, strict=False):
            node.mesh.is_visible = bool(s)
        gl = _SharedGL.get(self.width, self.height, 4 if self.antialias else 0)
        flags = pyrender.RenderFlags.FLAT | pyrender.RenderFlags.SKIP_CULL_FACES
        color, depth = gl.render(pr, flags=flags)
        return np.ascontiguousarray(color[..., :3]), depth.astype(np.float32, copy=False)

    def close(self) -> None:
        """Drop this renderer's scene. Safe to call twice; the shared GL context lives on
        until the process exits (see the module docstring)."""
        self._scene, self._pr, self._cam_node = None, None, None
        self._closed = True
        _OPEN_RENDERERS.discard(self)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_pr"], state["_cam_node"], state["_chunks"] = None, None, []  # GL objects
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if not self._closed:
            _OPEN_RENDERERS.add(self)
