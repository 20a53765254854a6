"""Palette PNGs: same picture size, at most 256 colours, close to the original, smaller."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image


def _plot_like() -> np.ndarray:
    img = np.full((120, 160, 3), 255, np.uint8)
    img[20:100, 30] = (0, 0, 0)
    yy, xx = np.mgrid[0:120, 0:160]
    img[(np.abs(yy - (100 - 0.5 * xx)) < 1.5) & (xx > 30)] = (31, 119, 180)
    img[60:80, 100:140] = np.linspace(0, 255, 40, dtype=np.uint8)[None, :, None]
    return img


def test_palette_png_keeps_the_picture_in_at_most_256_colours(tmp_path):
    from pointnav_env.png import main, palette_png, write_image

    rgb = _plot_like()
    out = Image.open(io.BytesIO(palette_png(rgb)))
    assert out.mode == "P" and out.size == (160, 120)
    back = np.asarray(out.convert("RGB")).astype(int)
    assert (back == rgb).all()                      # under 256 colours: exact
    assert (back[rgb[..., 0] == 255] == 255).all()  # the white background stays white
    # a folder's PNGs re-encoded in place get smaller and decode to the same size
    noisy = np.random.default_rng(0).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    Image.fromarray(np.repeat(np.repeat(noisy, 4, 0), 4, 1)).save(tmp_path / "a.png")
    before = (tmp_path / "a.png").stat().st_size
    assert main([str(tmp_path)]) == 0
    assert (tmp_path / "a.png").stat().st_size < before
    assert Image.open(tmp_path / "a.png").size == (256, 256)
    write_image(rgb, tmp_path / "b.png")
    assert Image.open(tmp_path / "b.png").mode == "P"
