from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pointnav_env import conventions as C


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-50, 50), y=st.floats(-50, 50), res=st.sampled_from([0.025, 0.05, 0.1]),
       x0=st.floats(-60, -51), y1=st.floats(51, 60))
def test_world_cell_round_trip(x, y, res, x0, y1):
    grid = C.GridSpec(x_min=x0, y_max=y1, resolution=res, shape=(3000, 3000))
    rc = grid.world_to_cell(np.array([x, y]))
    back = grid.cell_to_world(rc)
    # the cell centre is within half a cell of the point, and maps back to the same cell
    assert abs(back[0] - x) <= res / 2 + 1e-9 and abs(back[1] - y) <= res / 2 + 1e-9
    assert tuple(grid.world_to_cell(back)) == tuple(rc)


def test_grid_orientation_rows_go_down_columns_go_right():
    g = C.GridSpec(x_min=0.0, y_max=10.0, resolution=1.0, shape=(10, 10))
    assert tuple(g.world_to_cell(np.array([0.5, 9.5]))) == (0, 0)  # top-left
    assert tuple(g.world_to_cell(np.array([9.5, 0.5]))) == (9, 9)  # bottom-right
    assert tuple(g.world_to_cell(np.array([3.2, 9.9]))) == (0, 3)
    assert g.contains(np.array([[0, 0], [10, 0], [-1, 3]])).tolist() == [True, False, False]


def test_world_to_pixel_matrix_matches_cell_centres():
    g = C.GridSpec(x_min=-2.0, y_max=3.0, resolution=0.05, shape=(100, 80))
    rc = np.array([[0, 0], [10, 7], [99, 79]])
    xy = g.cell_to_world(rc)
    uv = xy @ g.world_to_pixel_matrix()[:, :2].T + g.world_to_pixel_matrix()[:, 2]
    np.testing.assert_allclose(uv, rc[:, ::-1], atol=1e-9)


def test_covering_grid_contains_the_box():
    g = C.GridSpec.covering(np.array([-1.03, 2.0]), np.array([4.0, 7.51]), 0.05, margin=0.1)
    assert g.x_min <= -1.13 + 1e-9 and g.x_max >= 4.1 - 1e-9
    assert g.y_min <= 1.9 + 1e-9 and g.y_max >= 7.61 - 1e-9


def test_up_axis_rotations_map_up_to_z_and_are_proper():
    for axis, vec in {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1], "-x": [-1, 0, 0],
                      "-y": [0, -1, 0], "-z": [0, 0, -1]}.items():
        R = C.up_axis_rotation(axis)[:3, :3]
        np.testing.assert_allclose(R @ np.array(vec, float), [0, 0, 1], atol=1e-12)
        assert math.isclose(np.linalg.det(R), 1.0)
    # glTF Y-up: forward -Z becomes +Y
    np.testing.assert_allclose(C.up_axis_rotation("y")[:3, :3] @ [0, 0, -1.0], [0, 1, 0])


def test_habitat_frame_round_trip():
    p = np.random.default_rng(0).normal(size=(20, 3))
    np.testing.assert_allclose(C.world_to_habitat(C.habitat_to_world(p)), p)
    # Habitat's up (+Y) is our +Z
    np.testing.assert_allclose(C.habitat_to_world(np.array([0, 1.0, 0])), [0, 0, 1.0])


def test_wrap_angle():
    assert math.isclose(C.wrap_angle(3 * math.pi / 2), -math.pi / 2)
    np.testing.assert_allclose(C.wrap_angle(np.array([0.0, 2 * math.pi, -3 * math.pi])),
                               [0.0, 0.0, -math.pi], atol=1e-12)


def test_local_map_grid_agent_frame():
    g = C.local_map_grid()
    assert g.shape == (128, 128, 2)
    # bottom-centre cells are just ahead of the agent, row 0 is 3.2 m away
    np.testing.assert_allclose(g[127, 64], [0.0125, -0.0125])
    np.testing.assert_allclose(g[0, 63], [3.2 - 0.0125, 0.0125])
    # pose: heading +Y (yaw 90 deg) maps "forward" onto +Y
    w = C.local_map_grid((1.0, 2.0, math.pi / 2))
    np.testing.assert_allclose(w[0, 64], [1.0 + 0.0125, 2.0 + 3.2 - 0.0125], atol=1e-9)


def test_difficulty_thresholds():
    assert [C.difficulty_of(d) for d in (0.5, 4.999, 5.0, 9.99, 10.0, 29)] == [
        "easy", "easy", "medium", "medium", "hard", "hard"]


def test_map_classes():
    assert (C.UNKNOWN, C.OCCUPIED, C.FREE) == (0, 1, 2)


def test_world_to_cell_one_point_equals_the_batched_path():
    """The scalar fast path floors the same IEEE quotients as the array path, also on cell
    boundaries (multiples of the resolution) and for non-finite input."""
    rng = np.random.default_rng(0)
    g = C.GridSpec(-24.025, 24.025, 0.05, (961, 961))
    pts = np.concatenate([rng.uniform(-30, 30, (3000, 2)),
                          np.round(rng.uniform(-30, 30, (3000, 2)) * 20) / 20])
    batched = g.world_to_cell(pts)
    assert all(np.array_equal(g.world_to_cell(p), b) for p, b in zip(pts, batched, strict=True))
    odd = np.array([np.nan, 1.0])
    with np.errstate(invalid="ignore"):  # NaN cast to int64: whatever numpy gives, both ways
        assert np.array_equal(g.world_to_cell(odd), g.world_to_cell(odd[None])[0])
