"""Small rigid-body kinematics shared by the body proxy and the actuator line geometry."""
from __future__ import annotations

import math

import numpy as np


def rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix body -> flume frame for Z-Y-X (yaw, pitch, roll) Euler angles [rad]."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def cross(a, b) -> np.ndarray:
    """a × b for 3-vectors (numpy's cross is slow for one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def point_kinematics(position: np.ndarray, velocity: np.ndarray, point: np.ndarray):
    """Displacement [m] and velocity [m/s] of a body point from its equilibrium position.

    position, velocity: 6-vectors of the reference point (surge, sway, heave [m]; roll,
    pitch, yaw [rad]) and their rates; point: the point in body coordinates [m].  Angular
    velocity is taken as the Euler-angle rates (small angles).
    """
    r = rotation(position[3], position[4], position[5]) @ point
    displacement = position[:3] + r - point
    point_velocity = velocity[:3] + cross(velocity[3:], r)
    return displacement, point_velocity


def wrench_about(force: np.ndarray, application: np.ndarray, about: np.ndarray) -> np.ndarray:
    """6-vector (F, M) of a force [N] applied at `application` [m], moments about `about`."""
    return np.concatenate([force, cross(application - about, force)])
