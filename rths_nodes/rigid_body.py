"""Small rigid-body kinematics shared by the body proxy and the actuator's lever arm."""
from __future__ import annotations

import math

import numpy as np
from numba import njit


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


@njit(cache=True)
def rotate(roll: float, pitch: float, yaw: float, point: np.ndarray) -> np.ndarray:
    """`rotation`(roll, pitch, yaw) @ point, written out so that it compiles."""
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    px, py, pz = point[0], point[1], point[2]
    return np.array([cy * cp * px + (cy * sp * sr - sy * cr) * py + (cy * sp * cr + sy * sr) * pz,
                     sy * cp * px + (sy * sp * sr + cy * cr) * py + (sy * sp * cr - cy * sr) * pz,
                     -sp * px + cp * sr * py + cp * cr * pz])


@njit(cache=True)
def point_kinematics(position: np.ndarray, velocity: np.ndarray, point: np.ndarray):
    """Displacement [m] and velocity [m/s] of a body point from its equilibrium position.

    position, velocity: 6-vectors of the reference point (surge, sway, heave [m]; roll,
    pitch, yaw [rad]) and their rates; point: the point in body coordinates [m].  Angular
    velocity is taken as the Euler-angle rates (small angles).
    """
    r = rotate(position[3], position[4], position[5], point)
    w = velocity[3:]
    displacement = position[:3] + r - point
    point_velocity = velocity[:3] + np.array([w[1] * r[2] - w[2] * r[1],
                                              w[2] * r[0] - w[0] * r[2],
                                              w[0] * r[1] - w[1] * r[0]])
    return displacement, point_velocity
