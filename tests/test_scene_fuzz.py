"""Scene-file fuzzing (slow): 50 generated files -- clean rooms in every supported format,
rooms with degenerate, zero-area, duplicate or NaN faces, a million-triangle soup, meshes
with no floor, 1 km wide, a room too small to stand in, empty files and non-mesh files
with mesh names -- each put through ``IndoPointNav-v0`` (make, reset, 30 random steps) in a
spawned worker. Each must either navigate or fail with one of the project's named errors
whose message says what is wrong; a crash (the worker dies), a hang (no answer within the
time limit) or any other exception fails the test."""

from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np
import pytest
import trimesh

pytestmark = pytest.mark.slow

NAMED_ERRORS = ("SceneFileError", "EpisodeGenerationError", "UnreachableError", "StoreyError")
FORMATS = (".glb", ".ply", ".obj", ".stl", ".off")
CASE_TIMEOUT_S = 240


def _room(rng: np.random.Generator, width: float | None = None, depth: float | None = None,
          boxes: int | None = None) -> trimesh.Trimesh:
    """A floor slab, four 2.5 m walls and a few boxes (metres, Z up)."""
    w = rng.uniform(3, 8) if width is None else width
    d = rng.uniform(3, 8) if depth is None else depth
    parts = [trimesh.creation.box([w, d, 0.1], trimesh.transformations.translation_matrix(
        [0, 0, -0.05]))]
    for sx, sy, ex, ey in ((0, d / 2, w, 0.1), (0, -d / 2, w, 0.1), (w / 2, 0, 0.1, d),
                           (-w / 2, 0, 0.1, d)):
        parts.append(trimesh.creation.box([ex, ey, 2.5], trimesh.transformations.
                                          translation_matrix([sx, sy, 1.25])))
    for _ in range(int(rng.integers(0, 4)) if boxes is None else boxes):
        size = rng.uniform(0.3, 0.9, 3)
        at = [rng.uniform(-w / 3, w / 3), rng.uniform(-d / 3, d / 3), size[2] / 2]
        parts.append(trimesh.creation.box(size, trimesh.transformations.translation_matrix(at)))
    return trimesh.util.concatenate(parts)


def _with_faces(mesh: trimesh.Trimesh, extra_vertices: np.ndarray,
                extra_faces: np.ndarray) -> trimesh.Trimesh:
    v = np.concatenate([mesh.vertices, extra_vertices])
    f = np.concatenate([mesh.faces, extra_faces + len(mesh.vertices)])
    return trimesh.Trimesh(v, f, process=False)


def _degenerate(rng):  # collinear triangles scattered in the room
    m, n = _room(rng), int(rng.integers(10, 200))
    a, b = rng.uniform(-2, 2, (n, 3)), rng.uniform(-2, 2, (n, 3))
    tri = np.stack([a, b, (a + b) / 2], 1).reshape(-1, 3)
    return _with_faces(m, tri, np.arange(3 * n).reshape(n, 3))


def _zero_area(rng):  # faces that repeat a vertex
    m = _room(rng)
    n = int(rng.integers(10, 200))
    i = rng.integers(0, len(m.vertices), n)
    faces = np.concatenate([m.faces, np.stack([i, i, rng.integers(0, len(m.vertices), n)], 1)])
    return trimesh.Trimesh(m.vertices, faces, process=False)


def _duplicate_faces(rng):
    m = _room(rng)
    return trimesh.Trimesh(m.vertices, np.concatenate([m.faces, m.faces]), process=False)


def _nan_vertices(rng):
    m = _room(rng)
    v = np.array(m.vertices)
    v[rng.choice(len(v), int(rng.integers(1, 6)), replace=False)] = \
        rng.choice([np.nan, np.inf, -np.inf])
    return trimesh.Trimesh(v, m.faces, process=False)


def _soup(rng, n: int = 1_000_000):  # random triangles filling a 10 m box
    centres = rng.uniform([-5, -5, 0], [5, 5, 3], (n, 1, 3))
    tri = (centres + rng.normal(0, 0.05, (n, 3, 3))).reshape(-1, 3)
    return trimesh.Trimesh(tri, np.arange(3 * n).reshape(n, 3), process=False)


def _no_floor(rng):  # walls (or a floating ball) only
    if rng.random() < 0.5:
        return trimesh.creation.icosphere(3, radius=rng.uniform(0.5, 3))
    w = rng.uniform(2, 6)
    return trimesh.Trimesh([[0, 0, 0], [w, 0, 0], [w, 0, 2.5], [0, 0, 2.5]],
                           [[0, 1, 2], [0, 2, 3]])


def _huge(rng):  # a room 1 km wide
    return _room(rng, width=1000.0, depth=rng.uniform(3, 1000.0), boxes=2)


def _tiny(rng):  # a room too small for the agent
    return _room(rng, width=rng.uniform(0.1, 0.3), depth=rng.uniform(0.1, 0.3), boxes=0)


def _upside_down(rng):
    m = _room(rng)
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0]))
    return m


def _far_away(rng):  # a room a thousand kilometres from the origin (float precision)
    m = _room(rng)
    m.apply_translation([rng.uniform(-1e6, 1e6), rng.uniform(-1e6, 1e6), 0.0])
    return m


def _single_triangle(rng):
    s = rng.uniform(0.5, 5)
    return trimesh.Trimesh([[0, 0, 0], [s, 0, 0], [0, s, 0]], [[0, 1, 2]])


MESH_CASES = {  # name: (builder, how many)
    "room": (_room, 8), "degenerate": (_degenerate, 5), "zero_area": (_zero_area, 5),
    "duplicate_faces": (_duplicate_faces, 1), "nan_vertices": (_nan_vertices, 5),
    "soup_1m": (_soup, 1), "no_floor": (_no_floor, 4), "huge_1km": (_huge, 3),
    "tiny": (_tiny, 3), "upside_down": (_upside_down, 3), "single_triangle": (_single_triangle, 2),
    "far_away": (_far_away, 1),
}
BYTES_CASES = {  # name: (suffix, bytes)
    "empty_glb": (".glb", b""), "empty_ply": (".ply", b""), "empty_obj": (".obj", b""),
    "text_as_glb": (".glb", b"this is not a mesh\n"),
    "png_as_glb": (".glb", b"\x89PNG\r\n\x1a\n" + bytes(64)),
    "json_as_gltf": (".gltf", b'{"asset": {"version": "2.0"}, "meshes": [{}]}'),
    "random_as_ply": (".ply", np.random.default_rng(1).bytes(4096)),
    "truncated_glb": (".glb", b"glTF\x02\x00\x00\x00\xff\xff\x00\x00JSON"),
    "points_ply": (".ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                   b"property float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n"),
}


def _write_cases(folder: Path) -> list[Path]:
    rng = np.random.default_rng(0)
    paths = []
    for name, (build, count) in MESH_CASES.items():
        for k in range(count):
            mesh = build(rng)
            suffix = FORMATS[k % len(FORMATS)] if name not in ("soup_1m", "huge_1km") else ".ply"
            path = folder / f"{name}_{k}{suffix}"
            mesh.export(path)
            paths.append(path)
    for name, (suffix, data) in BYTES_CASES.items():
        (folder / f"{name}{suffix}").write_bytes(data)
        paths.append(folder / f"{name}{suffix}")
    return paths


def _navigate(path: str) -> tuple[str, str]:
    """In a worker: make the env on ``path``, reset, take 30 random steps. Returns ("ok",
    summary) or (exception type name, message)."""
    import os

    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import gymnasium as gym

    import pointnav_env  # noqa: F401

    try:
        env = gym.make("IndoPointNav-v0", scenes=[path], disable_env_checker=True)
        obs, _ = env.reset(seed=0)
        rng = np.random.default_rng(0)
        for _ in range(30):
            obs, *_ = env.step(int(rng.integers(1, 4)))
        assert np.isfinite(obs["pointgoal_with_gps_compass"]).all()
        env.close()
        return "ok", f"rgb {obs['rgb'].shape}"
    except Exception as e:  # the test classifies it
        return type(e).__name__, str(e)


def test_fifty_fuzzed_scene_files_navigate_or_fail_with_a_named_error(tmp_path):
    paths = _write_cases(tmp_path)
    assert len(paths) == 50
    outcomes: dict[str, tuple[str, str]] = {}
    with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as pool:
        futures = {p.name: pool.submit(_navigate, str(p)) for p in paths}
        for name, fut in futures.items():
            try:
                outcomes[name] = fut.result(timeout=CASE_TIMEOUT_S)
            except BrokenProcessPool:
                pytest.fail(f"{name}: the worker process crashed")
            except TimeoutError:
                pytest.fail(f"{name}: no answer within {CASE_TIMEOUT_S} s (a hang)")
    bad = {n: o for n, o in outcomes.items() if o[0] not in ("ok", *NAMED_ERRORS)}
    assert not bad, f"unhandled exceptions: {bad}"
    for name, (kind, message) in outcomes.items():
        if kind != "ok":  # a named error says which file and what is wrong
            assert len(message) > 20, (name, message)
    ok = {n for n, o in outcomes.items() if o[0] == "ok"}
    assert {f"room_{k}" for k in range(8)} <= {n.rsplit(".", 1)[0] for n in ok}, outcomes
    assert not any(n.startswith(("empty", "text", "png", "json", "random", "truncated",
                                 "points", "no_floor")) for n in ok), outcomes
