"""Kinematics and filters against direct formulas."""
import math

import numpy as np
import pytest

from rths_nodes.filters import TrackingFilter, lowpass_gain, moving_average
from rths_nodes.rigid_body import point_kinematics, rotation


def test_point_kinematics_matches_the_rotation_matrix():
    rng = np.random.default_rng(5)
    for _ in range(50):
        pose, vel, point = rng.normal(size=6) * 0.3, rng.normal(size=6), rng.normal(size=3)
        d, v = point_kinematics(pose, vel, point)
        r = rotation(*pose[3:]) @ point
        np.testing.assert_allclose(d, pose[:3] + r - point, atol=1e-14)
        np.testing.assert_allclose(v, vel[:3] + np.cross(vel[3:], r), atol=1e-14)


def test_rotation_is_orthonormal_and_pitch_moves_the_keel_aft():
    r = rotation(0.2, -0.3, 0.5)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
    keel = rotation(0.0, 0.1, 0.0) @ np.array([0.0, 0.0, -1.0])
    assert keel[0] < 0   # positive pitch (bow down) swings the keel aft


def test_moving_average_and_lowpass():
    ring = np.zeros((3, 1))
    out = [moving_average(np.array([x]), ring, n)[0] for n, x in enumerate((3.0, 6.0, 9.0, 12.0))]
    assert out == [3.0, 4.5, 6.0, 9.0]
    # the low-pass step response reaches 1 − e^{-1} after one time constant
    f = TrackingFilter(1, 10.0, 1e-4, np.zeros(1))
    tau_steps = round(1 / (2 * math.pi * 10.0) / 1e-4)
    y = [f(np.ones(1))[0] for _ in range(tau_steps)]
    assert y[-1] == pytest.approx(1 - math.exp(-1), rel=0.01)
    assert lowpass_gain(10.0, 1e-4) == pytest.approx(1 - math.exp(-2 * math.pi * 1e-3))
