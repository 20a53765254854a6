"""Procedural surface materials: floor textures (wood, tile, carpet, stone), wall paint and
plaster, ceiling white. All drawn from one `numpy.random.Generator`.

Textures are small (128 x 128 px) tileable sRGB images; their world scale is given in
metres per texture repeat so that UVs can be computed from world coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pointnav_env.scenes.scene import Texture

TEXTURE_SIZE = 128

FLOOR_KINDS: tuple[str, ...] = ("wood", "tile", "carpet", "stone")
WALL_PAINTS: tuple[tuple[int, int, int], ...] = (
    (236, 232, 222), (225, 221, 210), (214, 222, 226), (228, 214, 196), (205, 214, 199),
    (240, 238, 233), (222, 205, 197), (200, 206, 215), (236, 226, 200), (190, 196, 186),
)
WOOD_TONES: tuple[tuple[int, int, int], ...] = (
    (170, 124, 80), (140, 96, 60), (196, 160, 112), (112, 76, 48), (184, 140, 96),
)
TILE_TONES: tuple[tuple[int, int, int], ...] = (
    (224, 224, 220), (196, 196, 192), (210, 200, 186), (170, 176, 180), (120, 124, 128),
)
CARPET_TONES: tuple[tuple[int, int, int], ...] = (
    (150, 140, 128), (120, 110, 100), (160, 150, 170), (110, 120, 130), (170, 160, 140),
)

# The "shifted" variant: paints, tones and floor patterns that the standard variant never
# uses, for a generalisation split (materials never seen in training).
SHIFTED_WALL_PAINTS: tuple[tuple[int, int, int], ...] = (
    (168, 188, 204), (204, 168, 146), (158, 174, 146), (214, 198, 150), (184, 164, 190),
    (140, 150, 160), (222, 180, 170),
)
SHIFTED_WOOD_TONES: tuple[tuple[int, int, int], ...] = ((92, 60, 44), (210, 184, 150),
                                                        (150, 80, 50))
SHIFTED_TILE_PAIRS: tuple[tuple[tuple[int, int, int], tuple[int, int, int]], ...] = (
    ((235, 235, 230), (40, 40, 45)), ((200, 180, 150), (120, 90, 70)),
    ((170, 200, 210), (240, 240, 240)),
)
MATERIAL_VARIANTS = ("standard", "shifted")

# Which floors a room type gets, with weights.
ROOM_FLOORS: dict[str, tuple[tuple[str, float], ...]] = {
    "living_room": (("wood", 0.6), ("carpet", 0.2), ("stone", 0.2)),
    "dining_room": (("wood", 0.6), ("tile", 0.2), ("stone", 0.2)),
    "kitchen": (("tile", 0.7), ("stone", 0.2), ("wood", 0.1)),
    "bedroom": (("wood", 0.5), ("carpet", 0.5)),
    "office": (("wood", 0.5), ("carpet", 0.5)),
    "bathroom": (("tile", 0.85), ("stone", 0.15)),
    "corridor": (("wood", 0.5), ("tile", 0.3), ("stone", 0.2)),
}


@dataclass
class SurfaceMaterial:
    """A surface's look: a texture (or none), its world size per repeat (m), and a base
    colour (RGB uint8) multiplied with it."""

    texture: Texture | None
    repeat_m: float
    color: tuple[int, int, int]


def _jitter(rgb: tuple[int, int, int], rng: np.random.Generator, amount: float = 12.0
            ) -> np.ndarray:
    return np.clip(np.asarray(rgb, float) + rng.normal(0.0, amount, 3), 0, 255)


def _pick(rng: np.random.Generator, options: tuple):
    """One of ``options``, uniformly."""
    return options[rng.integers(len(options))]


def _noise(rng: np.random.Generator, size: int, scale: int) -> np.ndarray:
    """Smooth tileable noise in [0, 1], (size, size): upsampled random grid, wrapped."""
    g = rng.random((scale, scale)).astype(np.float32)
    g = np.tile(g, (3, 3))
    big = cv2.resize(g, (3 * size, 3 * size), interpolation=cv2.INTER_CUBIC)
    out = big[size:2 * size, size:2 * size]
    return (out - out.min()) / max(1e-6, float(out.max() - out.min()))


def wood_texture(rng: np.random.Generator, base: np.ndarray, n_planks: int = 4) -> np.ndarray:
    """Planks running along the image's u axis, each a slightly different shade, with grain
    streaks and dark seams. (S, S, 3) uint8."""
    s = TEXTURE_SIZE
    img = np.zeros((s, s, 3), np.float32)
    plank_h = s // n_planks
    grain = _noise(rng, s, 24)
    streak = np.sin(np.linspace(0, 40 * np.pi, s))[None, :] * 0.5 + 0.5
    for i in range(n_planks):
        shade = base * rng.uniform(0.85, 1.12)
        rows = slice(i * plank_h, (i + 1) * plank_h)
        g = 0.82 + 0.18 * (0.6 * grain[rows] + 0.4 * np.roll(streak, rng.integers(s), axis=1))
        img[rows] = shade[None, None, :] * g[..., None]
        img[i * plank_h] *= 0.55  # seam between planks
        offset = int(rng.integers(s))
        img[rows, offset] *= 0.6  # butt joint
    return np.clip(img, 0, 255).astype(np.uint8)


def tile_texture(rng: np.random.Generator, base: np.ndarray, n_tiles: int = 2) -> np.ndarray:
    """Square tiles with light grout lines and a slight per-tile shade. (S, S, 3) uint8."""
    s = TEXTURE_SIZE
    step = s // n_tiles
    img = np.empty((s, s, 3), np.float32)
    mottle = 0.94 + 0.06 * _noise(rng, s, 16)
    for i in range(n_tiles):
        for j in range(n_tiles):
            img[i * step:(i + 1) * step, j * step:(j + 1) * step] = base * rng.uniform(0.94, 1.05)
    img *= mottle[..., None]
    grout = np.clip(base * 0.75 + 40, 0, 255)
    for k in range(n_tiles):
        img[k * step:k * step + 2] = grout
        img[:, k * step:k * step + 2] = grout
    return np.clip(img, 0, 255).astype(np.uint8)


def carpet_texture(rng: np.random.Generator, base: np.ndarray) -> np.ndarray:
    """Fine fibre noise over a soft mottle. (S, S, 3) uint8."""
    s = TEXTURE_SIZE
    fine = rng.normal(0.0, 1.0, (s, s)).astype(np.float32)
    fine = cv2.GaussianBlur(np.tile(fine, (3, 3)), (3, 3), 0.7)[s:2 * s, s:2 * s]
    coarse = _noise(rng, s, 8)
    f = 0.9 + 0.06 * fine + 0.08 * (coarse - 0.5)
    return np.clip(base[None, None, :] * f[..., None], 0, 255).astype(np.uint8)


def stone_texture(rng: np.random.Generator, base: np.ndarray) -> np.ndarray:
    """Large polished slabs with veins. (S, S, 3) uint8."""
    s = TEXTURE_SIZE
    n = _noise(rng, s, 6)
    veins = np.abs(np.sin(8.0 * np.pi * (n + 0.3 * _noise(rng, s, 12))))
    f = 0.9 + 0.1 * veins
    img = base[None, None, :] * f[..., None]
    img[:2] *= 0.8
    img[:, :2] *= 0.8
    return np.clip(img, 0, 255).astype(np.uint8)


def plaster_texture(rng: np.random.Generator) -> np.ndarray:
    """Near-white plaster grain, multiplied with the paint colour. (S, S, 3) uint8."""
    s = TEXTURE_SIZE
    n = 0.95 + 0.05 * _noise(rng, s, 32)
    fine = 0.015 * rng.normal(0.0, 1.0, (s, s))
    v = np.clip((n + fine) * 255.0, 0, 255).astype(np.uint8)
    return np.repeat(v[..., None], 3, axis=2)


def _weighted_choice(rng: np.random.Generator, options: tuple[tuple[str, float], ...]) -> str:
    names = [o[0] for o in options]
    w = np.array([o[1] for o in options], float)
    return names[int(rng.choice(len(names), p=w / w.sum()))]


def checker_texture(rng: np.random.Generator, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Two-tone checkerboard tiles (shifted variant). (S, S, 3) uint8."""
    s = TEXTURE_SIZE
    ii, jj = np.meshgrid(np.arange(s) // (s // 2), np.arange(s) // (s // 2), indexing="ij")
    img = np.where(((ii + jj) % 2 == 0)[..., None], a, b).astype(np.float32)
    img *= (0.95 + 0.05 * _noise(rng, s, 16))[..., None]
    return np.clip(img, 0, 255).astype(np.uint8)


def terrazzo_texture(rng: np.random.Generator, base: np.ndarray) -> np.ndarray:
    """Speckled terrazzo (shifted variant). (S, S, 3) uint8."""
    s = TEXTURE_SIZE
    img = np.tile(base.astype(np.float32), (s, s, 1))
    n = int(rng.integers(150, 300))
    ys, xs = rng.integers(0, s, n), rng.integers(0, s, n)
    cols = rng.uniform(0.4, 1.3, (n, 1)) * base
    for y, x, c in zip(ys, xs, cols, strict=False):
        cv2.circle(img, (int(x), int(y)), int(rng.integers(1, 4)), c.tolist(), -1)
    return np.clip(img, 0, 255).astype(np.uint8)


def _shifted_floor(rng: np.random.Generator, name: str) -> SurfaceMaterial:
    kind = ("diagonal_wood", "checker", "terrazzo")[int(rng.integers(3))]
    if kind == "diagonal_wood":
        base = _jitter(_pick(rng, SHIFTED_WOOD_TONES), rng)
        img = wood_texture(rng, base, n_planks=int(rng.integers(6, 9)))
        m = cv2.getRotationMatrix2D((TEXTURE_SIZE / 2, TEXTURE_SIZE / 2), 45, 1.42)
        img = cv2.warpAffine(img, m, (TEXTURE_SIZE, TEXTURE_SIZE), borderMode=cv2.BORDER_WRAP)
        repeat = rng.uniform(0.8, 1.2)
    elif kind == "checker":
        a, b = _pick(rng, SHIFTED_TILE_PAIRS)
        img, repeat = (checker_texture(rng, _jitter(a, rng, 5), _jitter(b, rng, 5)),
                       rng.uniform(0.5, 0.8))
    else:
        base = _jitter(_pick(rng, SHIFTED_WALL_PAINTS), rng, 8)
        img, repeat = terrazzo_texture(rng, base), rng.uniform(0.8, 1.2)
    return SurfaceMaterial(Texture(f"{name}:{kind}", img), float(repeat), (255, 255, 255))


def floor_material(
    rng: np.random.Generator, room_type: str, name: str, variant: str = "standard"
) -> SurfaceMaterial:
    """A floor for ``room_type``: kind drawn from :data:`ROOM_FLOORS`, colours jittered;
    ``variant="shifted"`` draws from patterns and tones the standard variant never uses."""
    if variant == "shifted":
        return _shifted_floor(rng, name)
    kind = _weighted_choice(rng, ROOM_FLOORS.get(room_type, ROOM_FLOORS["living_room"]))
    if kind == "wood":
        base = _jitter(_pick(rng, WOOD_TONES), rng)
        img, repeat = (
            wood_texture(rng, base, n_planks=int(rng.integers(3, 6))),
            rng.uniform(0.6, 1.0),
        )
    elif kind == "tile":
        base = _jitter(_pick(rng, TILE_TONES), rng, 8)
        n = int(rng.integers(1, 3))
        img, repeat = tile_texture(rng, base, n), n * rng.uniform(0.3, 0.6)
    elif kind == "carpet":
        base = _jitter(_pick(rng, CARPET_TONES), rng, 15)
        img, repeat = carpet_texture(rng, base), 0.5
    else:
        base = _jitter(_pick(rng, TILE_TONES), rng, 10)
        img, repeat = stone_texture(rng, base), rng.uniform(0.8, 1.2)
    return SurfaceMaterial(Texture(f"{name}:{kind}", img), float(repeat), (255, 255, 255))


def wall_material(
    rng: np.random.Generator, name: str, plaster: Texture, variant: str = "standard"
) -> SurfaceMaterial:
    """Painted plaster: a paint colour from :data:`WALL_PAINTS` (or the shifted paints),
    jittered."""
    paints = SHIFTED_WALL_PAINTS if variant == "shifted" else WALL_PAINTS
    paint = _jitter(_pick(rng, paints), rng, 6)
    return SurfaceMaterial(plaster, 1.5, tuple(int(c) for c in paint))
