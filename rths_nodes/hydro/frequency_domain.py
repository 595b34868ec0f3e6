"""Frequency-domain response of the linear body: the reference the time domain is checked
against (Capytaine's convention, x(t) = Re[X̂ e^{−iωt}]).

    [−ω² (M + A(ω)) − iω (B(ω) + B_lin) + C + C_moor] X̂ = X(ω)       (RAO per unit amplitude)

and the natural frequency of one DOF, ω_n² (m + A(ω_n)) = c, with its damping ratio.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from .database import HydroDatabase


def rao(db: HydroDatabase, omega: np.ndarray, mass: np.ndarray, stiffness: np.ndarray,
        linear_damping: np.ndarray | None = None) -> np.ndarray:
    """Response amplitude operator (nω, 6) complex [m/m, rad/m] at ω [rad/s] (interpolated
    database), for the 6×6 mass and restoring matrices about the database's origin."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    lin = np.zeros((6, 6)) if linear_damping is None else linear_damping
    out = np.empty((len(omega), 6), dtype=complex)
    for k, w in enumerate(omega):
        a, b = db.at(w)
        x = np.array([np.interp(w, db.omega, db.excitation[:, d].real)
                      + 1j * np.interp(w, db.omega, db.excitation[:, d].imag) for d in range(6)])
        impedance = -w ** 2 * (mass + a) - 1j * w * (b + lin) + stiffness
        out[k] = np.linalg.solve(impedance, x)
    return out


def natural_frequency(db: HydroDatabase, dof: int, mass: float, stiffness: float,
                      lo: float = 0.2, hi: float = 20.0) -> tuple[float, float]:
    """(ω_n [rad/s], damping ratio ζ = B(ω_n) / (2 ω_n (m + A(ω_n))) [-]) of one DOF."""
    def residual(w):
        return w ** 2 * (mass + db.at(w)[0][dof, dof]) - stiffness
    wn = brentq(residual, lo, hi)
    a, b = db.at(wn)
    return wn, b[dof, dof] / (2.0 * wn * (mass + a[dof, dof]))
