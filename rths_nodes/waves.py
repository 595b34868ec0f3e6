"""Irregular and regular long-crested seas at lab scale, as a sum of sinusoids.

The undisturbed elevation at the body axis is η(t) = Σ a_i cos(ω_i t + φ_i).  With the
Capytaine convention exp(−iωt) and complex excitation X(ω) per unit amplitude, the force is
F(t) = Σ a_i [Re X(ω_i) cos(ω_i t + φ_i) + Im X(ω_i) sin(ω_i t + φ_i)].  Phases come from a
seeded numpy Generator: same seed, same sea.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def jonswap(omega: np.ndarray, hs: float, tp: float, gamma: float = 3.3) -> np.ndarray:
    """JONSWAP spectral density S(ω) [m² s/rad] for Hs [m], Tp [s], peak enhancement γ [-].

    The Pierson–Moskowitz shape is scaled so that the spectrum's zeroth moment is Hs²/16
    exactly on the given frequency grid (normalised numerically, so the sea has the Hs asked).
    """
    omega = np.asarray(omega, dtype=float)
    wp = 2.0 * np.pi / tp
    sigma = np.where(omega <= wp, 0.07, 0.09)
    shape = omega ** -5 * np.exp(-1.25 * (wp / omega) ** 4) \
        * gamma ** np.exp(-((omega - wp) ** 2) / (2.0 * sigma ** 2 * wp ** 2))
    m0 = np.trapezoid(shape, omega) if omega.size > 1 else 1.0
    return shape * (hs ** 2 / 16.0) / m0


@dataclass(frozen=True)
class WaveComponents:
    """Frequencies ω [rad/s], amplitudes a [m] and phases φ [rad] of a sea state."""

    omega: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray

    @classmethod
    def calm(cls) -> 'WaveComponents':
        return cls(np.zeros(0), np.zeros(0), np.zeros(0))

    @classmethod
    def regular(cls, height: float, period: float) -> 'WaveComponents':
        """A regular wave of height H [m] (crest to trough) and period T [s]."""
        return cls(np.array([2.0 * np.pi / period]), np.array([height / 2.0]), np.zeros(1))

    @classmethod
    def irregular(cls, hs: float, tp: float, gamma: float, components: int,
                  omega_min: float, omega_max: float, rng: np.random.Generator
                  ) -> 'WaveComponents':
        """JONSWAP sea on an equally spaced grid, each frequency shifted randomly inside its bin
        (avoids an artificial repeat period), phases uniform on [0, 2π)."""
        d_omega = (omega_max - omega_min) / components
        omega = omega_min + d_omega * (np.arange(components) + rng.uniform(0.0, 1.0, components))
        density = jonswap(np.linspace(omega_min, omega_max, 2048), hs, tp, gamma)
        spectrum = np.interp(omega, np.linspace(omega_min, omega_max, 2048), density)
        amplitude = np.sqrt(2.0 * spectrum * d_omega)
        phase = rng.uniform(0.0, 2.0 * np.pi, components)
        return cls(omega, amplitude, phase)

    def elevation(self, t: float) -> float:
        """η(t) at the body axis [m]."""
        return float(np.dot(self.amplitude, np.cos(self.omega * t + self.phase)))


class ExcitationTable:
    """Complex wave excitation per unit amplitude X(ω) for the 6 DOFs [N/m, N m/m].

    Read from the CSV written by scripts/extract_hydro.py: columns omega, <dof>_re, <dof>_im.
    """

    def __init__(self, omega: np.ndarray, coefficients: np.ndarray):
        self.omega = omega                    # (n,) [rad/s]
        self.coefficients = coefficients      # (n, 6) complex

    @classmethod
    def from_csv(cls, path) -> 'ExcitationTable':
        data = np.genfromtxt(path, delimiter=',', names=True)
        dofs = ('surge', 'sway', 'heave', 'roll', 'pitch', 'yaw')
        try:
            coeff = np.column_stack([data[f'{d}_re'] + 1j * data[f'{d}_im'] for d in dofs])
            omega = np.asarray(data['omega'], dtype=float)
        except ValueError as exc:
            raise ValueError(f'{path}: excitation table lacks a column: {exc}') from None
        if not (np.all(np.isfinite(coeff)) and np.all(np.diff(omega) > 0)):
            raise ValueError(f'{path}: excitation table must be finite with increasing omega')
        return cls(omega, coeff)

    def at(self, omega: np.ndarray) -> np.ndarray:
        """X at the given frequencies (linear interpolation of real and imaginary parts),
        zero outside the table.  Shape (len(omega), 6)."""
        out = np.zeros((len(omega), 6), dtype=complex)
        for d in range(6):
            re = np.interp(omega, self.omega, self.coefficients[:, d].real, left=0.0, right=0.0)
            im = np.interp(omega, self.omega, self.coefficients[:, d].imag, left=0.0, right=0.0)
            out[:, d] = re + 1j * im
        return out


class WaveExcitation:
    """Excitation force time history for one sea state and body: F(t) (6,) [N, N m]."""

    def __init__(self, sea: WaveComponents, table: ExcitationTable, ramp_time: float = 0.0):
        self.sea = sea
        x = table.at(sea.omega) * sea.amplitude[:, None]
        self.re = np.ascontiguousarray(x.real.T)   # (6, n) [N, N m]
        self.im = np.ascontiguousarray(x.imag.T)
        self.ramp_time = ramp_time

    def ramp(self, t: float) -> float:
        """Half-cosine ramp from 0 to 1 over ramp_time [s]."""
        if self.ramp_time <= 0.0 or t >= self.ramp_time:
            return 1.0
        return 0.5 * (1.0 - np.cos(np.pi * t / self.ramp_time))

    def force(self, t: float) -> np.ndarray:
        if self.sea.omega.size == 0:
            return np.zeros(6)
        arg = self.sea.omega * t + self.sea.phase
        return self.ramp(t) * (self.re @ np.cos(arg) + self.im @ np.sin(arg))

    def elevation(self, t: float) -> float:
        return self.ramp(t) * self.sea.elevation(t)
