"""Irregular and regular long-crested seas at lab scale, as a sum of sinusoids.

The undisturbed elevation at the body axis is η(t) = Σ a_i cos(ω_i t + φ_i).  With the
Capytaine convention exp(−iωt) and complex excitation X(ω) per unit amplitude, the force is
F(t) = Σ a_i [Re X(ω_i) cos(ω_i t + φ_i) + Im X(ω_i) sin(ω_i t + φ_i)].  Phases come from a
seeded numpy Generator: same seed, same sea.

Sea states as WEC-Sim's users set them (waveClass): `regular` (H, T), `jonswap` and
`pierson_moskowitz` (IEC TS 62600-2 spectra from Hs and Tp) discretised into equally spaced
(each frequency jittered inside its bin) or equal-energy components, `elevation_file` (a
measured or designed η(t), WEC-Sim's etaImport, decomposed by FFT), and `calm`.  The numbers
are given at lab scale or, with `waves.scale: full`, at full scale and converted here by Froude
similitude (rths_nodes/froude.py).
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


def pierson_moskowitz(omega: np.ndarray, hs: float, tp: float) -> np.ndarray:
    """Pierson–Moskowitz (Bretschneider) density S(ω) [m² s/rad], IEC TS 62600-2:
    S(ω) = (5/16) Hs² ω_p⁴ ω⁻⁵ exp(−(5/4)(ω_p/ω)⁴), whose m0 is Hs²/16 exactly on [0, ∞)."""
    omega = np.asarray(omega, dtype=float)
    wp = 2.0 * np.pi / tp
    with np.errstate(divide='ignore', over='ignore', invalid='ignore'):
        s = 5.0 / 16.0 * hs ** 2 * wp ** 4 * omega ** -5 * np.exp(-1.25 * (wp / omega) ** 4)
    return np.where(omega > 0, s, 0.0)


def spectral_moment(omega: np.ndarray, density: np.ndarray, order: int) -> float:
    """m_n = ∫ ωⁿ S(ω) dω (trapezoid) [m² (rad/s)ⁿ]."""
    return float(np.trapezoid(np.asarray(omega) ** order * density, omega))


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

    @classmethod
    def from_spectrum(cls, density, components: int, omega_min: float, omega_max: float,
                      rng: np.random.Generator, method: str = 'equal_spacing'
                      ) -> 'WaveComponents':
        """Components of a spectral density `density(ω)` on [omega_min, omega_max] [rad/s].

        equal_spacing: bins of equal width, each frequency drawn uniformly inside its bin,
        a_i = √(2 S(ω_i) Δω).  equal_energy: bin edges chosen so each bin holds m0/N, the
        frequency at the bin's centre of energy, a_i = √(2 m0/N).  Phases uniform on [0, 2π).
        """
        grid = np.linspace(omega_min, omega_max, 4096)
        values = density(grid)
        if method == 'equal_energy':
            cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (values[1:] + values[:-1])
                                                          * np.diff(grid))])
            m0 = cumulative[-1]
            edges = np.interp(np.linspace(0.0, m0, components + 1), cumulative, grid)
            omega = np.empty(components)
            for i in range(components):
                inside = np.linspace(edges[i], edges[i + 1], 64)
                weight = density(inside)
                omega[i] = np.trapezoid(inside * weight, inside) / np.trapezoid(weight, inside)
            amplitude = np.full(components, np.sqrt(2.0 * m0 / components))
        elif method == 'equal_spacing':
            d_omega = (omega_max - omega_min) / components
            omega = omega_min + d_omega * (np.arange(components)
                                           + rng.uniform(0.0, 1.0, components))
            amplitude = np.sqrt(2.0 * np.interp(omega, grid, values) * d_omega)
        else:
            raise ValueError(f'unknown wave discretisation {method!r}')
        phase = rng.uniform(0.0, 2.0 * np.pi, components)
        return cls(omega, amplitude, phase)

    @classmethod
    def from_elevation(cls, t: np.ndarray, eta: np.ndarray, omega_min: float,
                       omega_max: float) -> 'WaveComponents':
        """The Fourier components of a sampled elevation record η(t_k) [s, m] (equally
        spaced), those between omega_min and omega_max [rad/s]: the record repeats with its
        length (WEC-Sim's etaImport).  The mean is dropped."""
        t = np.asarray(t, dtype=float)
        eta = np.asarray(eta, dtype=float)
        n = len(t)
        dt = (t[-1] - t[0]) / (n - 1)
        if n < 4 or not np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-9):
            raise ValueError('elevation record: need >= 4 equally spaced samples')
        spectrum = np.fft.rfft(eta - eta.mean())
        omega = 2.0 * np.pi * np.fft.rfftfreq(n, dt)
        amplitude = 2.0 * np.abs(spectrum) / n
        if n % 2 == 0:
            amplitude[-1] /= 2.0                     # the Nyquist term is not doubled
        phase = np.angle(spectrum) - omega * t[0]   # η = Σ a cos(ω (t − t0) + arg)
        keep = (omega >= omega_min) & (omega <= omega_max) & (amplitude > 0)
        return cls(omega[keep], amplitude[keep], np.mod(phase[keep], 2.0 * np.pi))

    def elevation(self, t: float) -> float:
        """η(t) at the body axis [m]."""
        return float(np.dot(self.amplitude, np.cos(self.omega * t + self.phase)))


class ExcitationTable:
    """Complex wave excitation per unit amplitude X(ω) for the 6 DOFs [N/m, N m/m].

    Read from the CSV that scripts/hydro_database.py derives from the BEM database
    (config/cylinder.nc): columns omega, <dof>_re, <dof>_im.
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


SPECTRA = ('jonswap', 'pierson_moskowitz', 'regular', 'elevation_file', 'calm')
DISCRETISATIONS = ('equal_spacing', 'equal_energy')


def read_elevation(path) -> tuple[np.ndarray, np.ndarray]:
    """t [s], η [m] from a CSV with header columns `time` and `elevation`."""
    data = np.genfromtxt(path, delimiter=',', names=True)
    try:
        return np.asarray(data['time'], dtype=float), np.asarray(data['elevation'], dtype=float)
    except ValueError:
        raise ValueError(f'{path}: an elevation record needs columns time, elevation') from None


def sea_from_params(params: dict, rng: np.random.Generator, froude=None) -> WaveComponents:
    """The sea state `wec_body.waves` describes, at lab scale, phases from `rng`.

    With `waves.scale: full` the heights [m], periods [s], frequencies [rad/s] and an
    elevation record are full-scale values, converted by Froude similitude (length ÷ λ,
    time ÷ √λ, frequency × √λ); `froude` is the run's FroudeScaling (needed then)."""
    spectrum = params['waves.spectrum']
    length = time = 1.0
    if params.get('waves.scale', 'lab') == 'full':
        if froude is None:
            raise ValueError('waves.scale = full needs the run\'s Froude scaling')
        length, time = froude.factor('length'), froude.factor('time')
    hs = params['waves.significant_height'] / length
    tp = params['waves.peak_period'] / time
    w_min, w_max = params['waves.min_frequency'] * time, params['waves.max_frequency'] * time
    method = params.get('waves.discretisation', 'equal_spacing')
    if spectrum == 'jonswap':
        if method == 'equal_spacing':            # today's default sea, bit for bit
            return WaveComponents.irregular(hs, tp, params['waves.gamma'],
                                            params['waves.components'], w_min, w_max, rng)
        grid = np.linspace(w_min, w_max, 2048)
        shape = jonswap(grid, hs, tp, params['waves.gamma'])
        return WaveComponents.from_spectrum(lambda w: np.interp(w, grid, shape),
                                            params['waves.components'], w_min, w_max, rng,
                                            method)
    if spectrum == 'pierson_moskowitz':
        return WaveComponents.from_spectrum(lambda w: pierson_moskowitz(w, hs, tp),
                                            params['waves.components'], w_min, w_max, rng,
                                            method)
    if spectrum == 'regular':
        return WaveComponents.regular(hs, tp)
    if spectrum == 'elevation_file':
        t, eta = read_elevation(params['waves.elevation_file'])
        return WaveComponents.from_elevation(t / time, eta / length, w_min, w_max)
    return WaveComponents.calm()
