"""`FurnitureModel`: one piece of furniture in its own frame, ready to be placed in a room.

Model frame: metres, Z up, the footprint's bounding box centred on the origin in X and Y, the
lowest point at ``z = 0``. The model's **front faces -Y** (the side a person uses: a sofa's
seat, a wardrobe's doors); its back is at ``y = +depth / 2`` and goes against a wall. This is
also where Sweet Home 3D's models face after their Y-up -> Z-up rotation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import trimesh

from pointnav_env.scenes.scene import LicenseRecord, Texture

Placement = Literal["wall", "corner", "center"]


@dataclass
class FurnitureModel:
    """A placeable piece of furniture.

    Attributes:
        category: semantic category (see ``scene.FURNITURE_CATEGORIES``).
        mesh: model-frame mesh (see the module docstring) with albedo in
            ``mesh.visual.vertex_colors`` (N, 4) uint8.
        blocks_view: tall and opaque (wardrobe, bookcase, fridge): it stops the amodal
            label's visibility rays.
        placement: where it usually stands: against a wall, in a corner, or free-standing.
        source: ``"procedural"`` or the catalog model id.
        license: attribution record for third-party models, ``None`` for procedural ones.
        texture, uv: optional image texture multiplied with the albedo, with (N, 2) UVs.
    """

    category: str
    mesh: trimesh.Trimesh
    blocks_view: bool
    placement: Placement
    source: str = "procedural"
    license: LicenseRecord | None = None
    texture: Texture | None = None
    uv: np.ndarray | None = None

    @property
    def width(self) -> float:
        """Extent along the model's X (left-right), metres."""
        return float(self.mesh.extents[0])

    @property
    def depth(self) -> float:
        """Extent along the model's Y (front-back), metres."""
        return float(self.mesh.extents[1])

    @property
    def height(self) -> float:
        """Extent along Z, metres."""
        return float(self.mesh.extents[2])

    def placed(self, x: float, y: float, yaw: float) -> trimesh.Trimesh:
        """A world-frame copy of the mesh: rotated by ``yaw`` (rad, CCW about Z) around the
        footprint centre, then moved so that the centre is at (x, y) on the floor."""
        m = self.mesh.copy()
        c, s = np.cos(yaw), np.sin(yaw)
        t = np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        m.apply_transform(t)
        return m
