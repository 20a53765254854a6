"""Figures and pictures as small PNG files: 256-colour palettes (plots, maps and the project's
128 px frames lose nothing visible; files shrink 3-7x), written atomically.

    python -m pointnav_env.png FILE_OR_FOLDER ...   # re-encode existing PNGs in place
"""

from __future__ import annotations

import io
import sys
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from pointnav_env.provenance import write_atomic

COLORS = 256


def palette_png(image: bytes | np.ndarray) -> bytes:
    """PNG bytes (or an (H, W, 3) uint8 RGB array) -> PNG bytes with a 256-colour palette
    (alpha dropped onto white)."""
    if isinstance(image, np.ndarray):
        im = Image.fromarray(np.ascontiguousarray(image, np.uint8))
    else:
        im = Image.open(io.BytesIO(image))
    if im.mode in ("RGBA", "LA", "P"):
        im = im.convert("RGBA")
        white = Image.new("RGBA", im.size, (255, 255, 255, 255))
        im = Image.alpha_composite(white, im)
    im = im.convert("RGB").quantize(COLORS, method=Image.Quantize.MEDIANCUT,
                                    dither=Image.Dither.NONE)
    out = io.BytesIO()
    im.save(out, format="PNG", optimize=True)
    return out.getvalue()


def write_figure(fig: Any, path: str | Path, dpi: float | None = None) -> Path:
    """Save a matplotlib figure to ``path`` as a palette PNG."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return write_atomic(path, palette_png(buf.getvalue()))


def write_image(rgb: np.ndarray, path: str | Path) -> Path:
    """Save an (H, W, 3) uint8 RGB picture to ``path`` as a palette PNG."""
    return write_atomic(path, palette_png(rgb))


def main(argv: list[str] | None = None) -> int:
    paths = [Path(p) for p in (sys.argv[1:] if argv is None else argv)]
    if not paths:
        print("usage: python -m pointnav_env.png FILE_OR_FOLDER ...", file=sys.stderr)
        return 2
    files = [f for p in paths for f in ([p] if p.is_file() else sorted(p.rglob("*.png")))]
    before = after = 0
    for f in files:
        data = f.read_bytes()
        small = palette_png(data)
        before, after = before + len(data), after + min(len(small), len(data))
        if len(small) < len(data):
            write_atomic(f, small)
    print(f"{len(files)} PNG files: {before / 1e6:.2f} MB -> {after / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
