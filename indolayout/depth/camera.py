"""The camera geometry of view synthesis: back-projecting a depth image, moving the points
into another camera of the same agent, projecting them and sampling that camera's image.

Camera model (the renderer's, ``pointnav_env.local_maps.visible_local_map``): a level
pinhole at the camera height, principal point at the image centre, square pixels, square
image, horizontal field of view ``hfov``. Camera frame (OpenCV): X right, Y down, Z forward
(the optical axis, the agent's heading). ``depth`` is z-depth (m along the optical axis).

In normalised image coordinates of ``F.grid_sample`` (``align_corners=False``: -1 and +1 are
the outer edges of the border pixels), a camera point (X, Y, Z) lands at
``(X / (Z t), Y / (Z t))`` with ``t = tan(hfov / 2)``; pixel centres are the cell centres of
that square.

Poses are SE(2) (x, y, yaw) in the agent's ground plane (``pointnav_env.se2``): forward is
+x, left is +y, yaw CCW. Both cameras sit at the same height, so the camera-to-camera motion
is a rotation about the camera's Y axis and a translation in its X-Z plane.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F


def normalised_pixel_grid(size: int, device: torch.device | str = "cpu") -> torch.Tensor:
    """(size, size, 2) float32 (x, y) of the pixel centres in [-1, 1] (``align_corners=False``
    convention): x grows to the right, y downward."""
    c = (torch.arange(size, dtype=torch.float32, device=device) + 0.5) / size * 2 - 1
    y, x = torch.meshgrid(c, c, indexing="ij")
    return torch.stack([x, y], -1)


def backproject(depth: torch.Tensor, hfov_deg: float) -> torch.Tensor:
    """depth (B, 1, S, S) z-depth (m) -> (B, 3, S, S) camera points (X, Y, Z) in m."""
    if depth.ndim != 4 or depth.shape[1] != 1 or depth.shape[2] != depth.shape[3]:
        raise ValueError(f"depth must be (B, 1, S, S), got shape {tuple(depth.shape)}")
    t = math.tan(math.radians(hfov_deg) / 2)
    grid = normalised_pixel_grid(depth.shape[-1], depth.device).permute(2, 0, 1)[None]
    z = depth
    return torch.cat([grid[:, :1] * t * z, grid[:, 1:] * t * z, z], 1)


def transform_points(points: torch.Tensor, relative: torch.Tensor) -> torch.Tensor:
    """Camera points of camera A (B, 3, S, S) -> the same points in camera B's frame.

    ``relative`` (B, 3): camera A's agent pose (x forward, y left, yaw) expressed in camera
    B's agent frame (``pointnav_env.se2.relative(pose_b, pose_a)``)."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    fwd, left = z, -x                                        # camera A -> agent A frame
    a, b, th = (relative[:, k].view(-1, 1, 1).to(points) for k in range(3))
    c, s = torch.cos(th), torch.sin(th)
    fwd_b = c * fwd - s * left + a                           # agent A -> agent B frame
    left_b = s * fwd + c * left + b
    return torch.stack([-left_b, y, fwd_b], 1)               # agent B -> camera B frame


def project(points: torch.Tensor, hfov_deg: float, min_z: float = 1e-3
            ) -> tuple[torch.Tensor, torch.Tensor]:
    """Camera points (B, 3, S, S) -> (grid (B, S, S, 2) for ``F.grid_sample``, in front
    (B, 1, S, S) bool: Z > ``min_z``)."""
    t = math.tan(math.radians(hfov_deg) / 2)
    z = points[:, 2:3]
    front = z > min_z
    zc = z.clamp_min(min_z)
    grid = torch.cat([points[:, :1] / (zc * t), points[:, 1:2] / (zc * t)], 1)
    return grid.permute(0, 2, 3, 1), front


def warp(source: torch.Tensor, target_depth: torch.Tensor, relative: torch.Tensor,
         hfov_deg: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Synthesise the target view from the source image.

    Args:
        source: (B, C, S, S) the source camera's image.
        target_depth: (B, 1, S, S) z-depth (m) of the target view (predicted).
        relative: (B, 3) the target's agent pose in the source's agent frame
            (``se2.relative(source_pose, target_pose)``).
        hfov_deg: horizontal field of view (deg), both cameras.

    Returns:
        (warped (B, C, S, S): the source sampled where each target pixel's 3-D point lands,
        valid (B, 1, S, S) bool: the point is in front of the source camera and inside its
        image).
    """
    pts = transform_points(backproject(target_depth, hfov_deg), relative)
    grid, front = project(pts, hfov_deg)
    inside = (grid.abs() <= 1).all(-1, keepdim=True).permute(0, 3, 1, 2)
    warped = F.grid_sample(source, grid.to(source.dtype), mode="bilinear",
                           padding_mode="border", align_corners=False)
    return warped, front & inside
