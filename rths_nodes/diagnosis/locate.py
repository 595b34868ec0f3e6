"""Noise floor and where the residual exceeds it: in time, in frequency, by operating regime.

Every statistic here is computed on the residual (measured − model) of one output, divided by
the noise floor σ of that output, and corrected for correlation between samples by an
effective sample count n_eff = n / τ_int (τ_int = 1 + 2 Σ ρ_k, the integrated
autocorrelation time of the noise).  Each location gives a statistic, its p-value under "the
residual is noise at the floor" and whether it passes a Bonferroni-corrected level.

Noise floor σ:
  periodic excitation  from the spread of the output between repeated periods (the model does
                       not enter): σ² = Σ_p Σ_n (y_p[n] − ȳ[n])² / (N_period (P − 1))
  otherwise            from the lag-one second difference d[n] = y[n] − (y[n−1] + y[n+1])/2 of
                       the measured output, σ = 1.4826·MAD(d)/√1.5, exact for white Gaussian
                       noise on a signal smooth at the sample rate, robust to isolated steps.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy import stats

logger = logging.getLogger(__name__)

ALPHA = 0.01            # family-wise significance level of every location test


@dataclass
class Periodicity:
    """A periodic stretch of a record: samples start … start + periods·length − 1."""

    start: int
    length: int
    periods: int


def detect_period(u: np.ndarray, min_periods: int = 2, tol: float = 1e-6) -> Periodicity | None:
    """Find the exactly repeating tail of an input record (a periodic excitation).

    The period is the lag at which the input repeats within tol·(its range) over the last
    stretch; the periodic part is then extended backwards as far as it repeats.
    """
    n = u.shape[0]
    if n < 64:
        return None
    scale = max(float(np.ptp(u)), 1e-300)
    x = u - u.mean()
    spec = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(spec * np.conj(spec))[:n]
    if ac[0] <= 0:
        return None
    ac = ac / ac[0] * n / (n - np.arange(n) + 1e-300)   # unbiased: per overlapping sample
    lo = 16
    seg = ac[lo:n // min_periods + 1]
    if seg.size < 3:
        return None
    peaks = np.flatnonzero((seg[1:-1] > seg[:-2]) & (seg[1:-1] >= seg[2:])) + 1
    candidates = peaks[np.argsort(-seg[peaks])][:20] + lo
    lags = sorted({int(c) + d for c in candidates
                   for d in range(-max(8, int(c) // 40), max(8, int(c) // 40) + 1)
                   if lo <= int(c) + d <= n // min_periods})
    for lag in lags:
        tail = u[n - lag:]
        if np.max(np.abs(u[n - 2 * lag:n - lag] - tail)) > tol * scale:
            continue
        start = n - 2 * lag
        while start - lag >= 0 and np.max(np.abs(u[start - lag:start] - tail)) <= tol * scale:
            start -= lag
        periods = (n - start) // lag
        if periods >= min_periods:
            return Periodicity(start, int(lag), int(periods))
    return None


def integrated_autocorrelation(r: np.ndarray, max_lag: int = 200) -> float:
    """τ_int = 1 + 2 Σ_{k≥1} ρ_k, summed until ρ first drops below 0.05 (≥ 1)."""
    r = r - r.mean()
    var = float(np.dot(r, r))
    if var <= 0.0:
        return 1.0
    tau = 1.0
    for k in range(1, min(max_lag, r.shape[0] // 4)):
        rho = float(np.dot(r[:-k], r[k:])) / var
        if rho < 0.05:
            break
        tau += 2.0 * rho
    return max(tau, 1.0)


def noise_floor(y: np.ndarray, periodic: Periodicity | None) -> tuple[float, str, float]:
    """Noise floor σ of a measured output [its unit], how it was found, and τ_int of it."""
    if periodic is not None and periodic.periods >= 2:
        seg = y[periodic.start:periodic.start + periodic.periods * periodic.length]
        per = seg.reshape(periodic.periods, periodic.length)
        dev = per - per.mean(axis=0)
        sigma2 = float(np.sum(dev ** 2)) / (periodic.length * (periodic.periods - 1))
        tau = integrated_autocorrelation(dev[0] * np.sqrt(periodic.periods /
                                                          (periodic.periods - 1)))
        return float(np.sqrt(sigma2)), f'repeated periods ({periodic.periods} × ' \
                                       f'{periodic.length} samples)', tau
    d = y[1:-1] - 0.5 * (y[:-2] + y[2:])
    mad = float(np.median(np.abs(d - np.median(d))))
    sigma = 1.4826 * mad / np.sqrt(1.5)      # robust to isolated steps and spikes
    return sigma, 'second difference of the measured output (white noise, MAD)', 1.0


def _p_chi2_mean(ms: float, n_eff: float) -> float:
    """P(mean of n_eff squared standard normals ≥ ms)."""
    return float(stats.chi2.sf(ms * n_eff, max(n_eff, 1.0)))


def locate_time(z: np.ndarray, tau: float, segments: int = 20, dataset: str = '',
                t: np.ndarray | None = None, alpha: float = ALPHA) -> list[dict]:
    """Mean-square normalised residual per time segment against χ²(n_eff)/n_eff."""
    out = []
    edges = np.linspace(0, z.shape[0], segments + 1).astype(int)
    level = alpha / segments
    for a, b in zip(edges[:-1], edges[1:]):
        ms = float(np.mean(z[a:b] ** 2))
        n_eff = (b - a) / tau
        p = _p_chi2_mean(ms, n_eff)
        out.append({'dataset': dataset, 't_start': float(t[a]) if t is not None else a,
                    't_end': float(t[b - 1]) if t is not None else b,
                    'mean_square_over_floor': ms, 'p_value': p, 'significant': p < level})
    return out


def locate_frequency(r: np.ndarray, u: np.ndarray, sigma: float, dt: float,
                     periodic: Periodicity | None, alpha: float = ALPHA) -> dict:
    """Residual power on excited lines, their harmonics and the other (non-excited) lines.

    Periodic: the residual averaged over the periods is tested line by line against the
    period-to-period spread of the residual (F(2, 2(P−1)) per line).  Otherwise: Welch
    spectra of residual and input; bands are compared with the white noise floor 2σ²dt.
    """
    if periodic is not None and periodic.periods >= 2:
        P, L = periodic.periods, periodic.length
        seg = r[periodic.start:periodic.start + P * L].reshape(P, L)
        useg = u[periodic.start:periodic.start + P * L].reshape(P, L)
        R = np.fft.rfft(seg, axis=1)
        U = np.abs(np.fft.rfft(useg[0] - useg[0].mean()))
        mean = R.mean(axis=0)
        var = np.sum(np.abs(R - mean) ** 2, axis=0) / (P * (P - 1))
        var = np.maximum(var, 1e-300)
        f = np.fft.rfftfreq(L, dt)
        F = np.abs(mean) ** 2 / var
        p = stats.f.sf(F, 2, 2 * (P - 1))
        excited = U > 1e-3 * U.max()
        excited[0] = False
        exc_idx = np.flatnonzero(excited)
        harmonic = np.zeros_like(excited)
        if exc_idx.size:
            # the lines not excited up to three times the highest excited one: where the
            # harmonics and intermodulation products of a nonlinearity fall
            line = np.arange(1, len(f))
            harmonic[line[(line <= 3 * exc_idx.max()) & ~excited[line]]] = True
        harmonic[0] = False
        nonexc = ~excited & ~harmonic
        nonexc[0] = False
        level = alpha / max(len(f) - 1, 1)
        classes = {}
        for name, mask in (('excited', excited), ('harmonic', harmonic),
                           ('non_excited', nonexc)):
            idx = np.flatnonzero(mask)
            sig = idx[p[idx] < level]
            classes[name] = {'lines': int(idx.size), 'significant_lines': int(sig.size),
                             'power_over_floor': float(np.mean(F[idx])) if idx.size else 0.0,
                             'strongest_hz': [float(f[i]) for i in sig[np.argsort(p[sig])][:5]]}
        return {'method': f'periodic ({P} periods of {L * dt:g} s), F-test per line',
                'classes': classes, 'f': f, 'line_F': F, 'excited_mask': excited}
    from scipy.signal import welch
    nper = int(min(r.shape[0], max(256, 2 ** int(np.log2(max(r.shape[0] // 8, 256))))))
    f, prr = welch(r, fs=1.0 / dt, nperseg=nper)
    _, puu = welch(u - u.mean(), fs=1.0 / dt, nperseg=nper)
    floor = 2.0 * sigma ** 2 * dt
    segs = max(1, 2 * r.shape[0] // nper - 1)
    excited = puu > 1e-3 * puu.max()
    excited[0] = False
    classes = {}
    level = alpha / 2
    for name, mask in (('excited', excited), ('non_excited', ~excited)):
        idx = np.flatnonzero(mask)
        ratio = float(np.mean(prr[idx]) / floor) if idx.size else 0.0
        dof = 2 * segs * max(idx.size, 1)
        p = float(stats.chi2.sf(ratio * dof, dof)) if idx.size else 1.0
        classes[name] = {'bins': int(idx.size), 'power_over_floor': ratio, 'p_value': p,
                         'significant': p < level}
    return {'method': 'Welch spectrum against the white noise floor', 'classes': classes,
            'f': f, 'psd_ratio': prr / floor, 'excited_mask': excited}


def regime_bins(regressors: dict[str, np.ndarray], dt: float) -> list[tuple[str, np.ndarray]]:
    """Boolean masks of operating regimes: velocity sign × size, force, position, acceleration
    quartiles, and ±20 ms neighbourhoods of velocity reversals."""
    bins = []
    for name, x in regressors.items():
        if name.startswith('velocity'):
            speed = np.abs(x)
            moving = speed > 1e-3 * max(float(speed.max()), 1e-300)
            bins.append((f'{name}: at rest', ~moving))
            qs = np.quantile(speed[moving], [1 / 3, 2 / 3]) if moving.any() else [0, 0]
            for sign, label in ((1, '+'), (-1, '-')):
                part = moving & (np.sign(x) == sign)
                if not part.any():
                    continue
                for lo, hi, size in ((0, qs[0], 'slow'), (qs[0], qs[1], 'medium'),
                                     (qs[1], np.inf, 'fast')):
                    bins.append((f'{name}: {label} {size}', part & (speed > lo) & (speed <= hi)))
            sign = np.sign(x)
            nz = np.flatnonzero(sign != 0)
            rev = nz[1:][sign[nz[1:]] != sign[nz[:-1]]]
            near = np.zeros(x.shape[0], bool)
            w = max(1, int(round(0.02 / dt)))
            for i in rev:
                near[max(0, i - w):i + w] = True
            if rev.size:
                bins.append((f'{name}: near reversals', near))
                bins.append((f'{name}: away from reversals', ~near))
        elif name.startswith(('force', 'position', 'acceleration', 'input')):
            if np.ptp(x) <= 0:
                continue
            qs = np.quantile(x, [0.25, 0.5, 0.75])
            edges = [-np.inf, *qs, np.inf]
            for i in range(4):
                bins.append((f'{name}: quartile {i + 1} ({edges[i]:.4g} … {edges[i + 1]:.4g})',
                             (x > edges[i]) & (x <= edges[i + 1])))
    return [(label, m) for label, m in bins if m.sum() >= 20]


def locate_regimes(z: np.ndarray, tau: float, regressors: dict[str, np.ndarray], dt: float,
                   alpha: float = ALPHA) -> list[dict]:
    """Per regime bin: the mean normalised residual (z-test, bias) and its mean square (χ²)."""
    bins = regime_bins(regressors, dt)
    level = alpha / max(2 * len(bins), 1)
    out = []
    for label, mask in bins:
        n_eff = mask.sum() / tau
        mean = float(np.mean(z[mask]))
        zstat = mean * np.sqrt(n_eff)
        p_bias = float(2 * stats.norm.sf(abs(zstat)))
        ms = float(np.mean(z[mask] ** 2))
        p_ms = _p_chi2_mean(ms, n_eff)
        out.append({'regime': label, 'samples': int(mask.sum()), 'mean_over_floor': mean,
                    'z': float(zstat), 'p_bias': p_bias, 'mean_square_over_floor': ms,
                    'p_mean_square': p_ms, 'significant': bool(min(p_bias, p_ms) < level)})
    return out
