"""SE(2) frame math (pointnav_env.se2): group laws by property tests, and the sites that
use it agree with the frame conventions."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pointnav_env import se2

coord = st.floats(-50.0, 50.0, allow_nan=False)
angle = st.floats(-10.0, 10.0, allow_nan=False)
poses = st.tuples(coord, coord, angle)


def _close(a, b, atol=1e-9):
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape[-1] == 3:  # compare yaw on the circle
        d = np.abs(np.asarray(se2.wrap_angle(a[..., 2] - b[..., 2])))
        return np.allclose(a[..., :2], b[..., :2], atol=atol) and np.all(d <= atol)
    return np.allclose(a, b, atol=atol)


@settings(max_examples=200, deadline=None)
@given(poses, poses)
def test_relative_inverts_compose(a, b):
    assert _close(se2.compose(a, se2.relative(a, b)), b, 1e-7)
    assert _close(se2.relative(a, se2.compose(a, b)), b, 1e-7)


@settings(max_examples=200, deadline=None)
@given(poses, poses, poses)
def test_compose_is_associative(a, b, c):
    assert _close(se2.compose(se2.compose(a, b), c), se2.compose(a, se2.compose(b, c)), 1e-7)


@settings(max_examples=200, deadline=None)
@given(poses)
def test_inverse_gives_identity_both_ways(a):
    assert _close(se2.compose(a, se2.inverse(a)), (0, 0, 0), 1e-7)
    assert _close(se2.compose(se2.inverse(a), a), (0, 0, 0), 1e-7)
    assert _close(se2.relative(a, (0, 0, 0)), se2.inverse(a), 1e-7)


@settings(max_examples=200, deadline=None)
@given(poses, st.lists(st.tuples(coord, coord), min_size=1, max_size=5))
def test_points_round_trip_and_keep_distances(a, pts):
    p = np.array(pts, float)
    local = se2.to_frame(a, p)
    assert _close(se2.from_frame(a, local), p, 1e-7)
    assert np.allclose(np.linalg.norm(local, axis=-1), np.linalg.norm(p - np.array(a[:2]), axis=-1),
                       atol=1e-7)
    # a point moved by a pose is where compose puts that pose's origin
    f, l = local[0]
    assert _close(se2.compose(a, (f, l, 0.0))[:2], p[0], 1e-7)


@settings(max_examples=200, deadline=None)
@given(poses, st.floats(0.01, 30.0), st.floats(-3.1, 3.1))
def test_polar_round_trip(a, rho, phi):
    p = se2.from_polar(a, rho, phi)
    r, f = se2.polar_in_frame(a, p)
    assert math.isclose(r, rho, abs_tol=1e-7)
    assert abs(math.remainder(f - phi, 2 * math.pi)) < 1e-6


def test_conventions_by_hand():
    """Facing +Y (yaw 90 deg), a point 1 m along +Y is straight ahead, one along -X is on the
    left; moving 1 m forward and turning left a quarter ends at (0, 1) facing -X."""
    a = (0.0, 0.0, math.pi / 2)
    assert _close(se2.to_frame(a, np.array([0.0, 1.0])), [1.0, 0.0])
    assert _close(se2.to_frame(a, np.array([-1.0, 0.0])), [0.0, 1.0])
    assert _close(se2.compose(a, (1.0, 0.0, math.pi / 2)), (0.0, 1.0, math.pi))
    assert _close(se2.polar_in_frame((1.0, 1.0, 0.0), (1.0, 3.0)), [2.0, math.pi / 2])
