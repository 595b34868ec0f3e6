"""Noise floor and where the residual exceeds it: in time, in frequency, by operating regime.

Every statistic here is computed on the residual (measured − model) of one output, divided by
the noise floor σ of that output, and corrected for correlation between samples by an
effective sample count n_eff = n / τ_int (τ_int = 1 + 2 Σ ρ_k, the integrated
autocorrelation time of the noise).  Each location gives a statistic, its p-value under "the
residual is noise at the floor" and whether it passes a Bonferroni-corrected level.

Noise floor σ: always two estimates, the first is used, both are reported, and a warning is
written when they differ by more than FLOOR_DISAGREEMENT (never the second difference alone,
which counts signal as noise once the dynamics reach a tenth of the sampling rate):
  periodic excitation  (1) the spread of the output between repeated periods (the model does
                       not enter): σ² = Σ_p Σ_n (y_p[n] − ȳ[n])² / (N_period (P − 1)), the
                       first period left out when there are three or more (it holds the
                       transient into the excitation);
                       (2) the non-excited lines of the period-averaged output ȳ above the
                       harmonics of the excited ones, σ² = P·median|Ȳ_k|²/(ln 2·N_period)
                       (white noise: |Ȳ_k|² is exponential with mean N_period·σ²/P).
  otherwise            (1) the residual spectrum above the dynamics: the Welch spectrum of the
                       output in its quietest bands (white noise: one-sided PSD 2σ²·dt);
                       (2) a high-order smooth fit: the residual of a local polynomial
                       (Savitzky–Golay, order SMOOTH_ORDER over SMOOTH_WINDOW samples) with
                       its degrees of freedom restored, σ = 1.4826·MAD(r)/√(1 − s₀).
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
    stretch; the periodic part is then extended backwards as far as it repeats.  A period in
    which the input does not vary (by more than tol·(its range)) excites nothing: a held
    input repeats at every lag, and HSM150's torque step (one step, then constant) was taken
    for 624 periods of 16 samples, its output's drift for noise (a floor 37× the smooth
    fit's), and its residual called 0.77× that floor.
    """
    n = u.shape[0]
    if n < 64:
        return None
    scale = max(float(np.ptp(u)), 1e-300)
    lo = 16
    if n // min_periods + 1 - lo < 3:
        return None
    # candidate lags: autocorrelation peaks of the input and of its first difference (a ramp
    # into the excitation dominates the former)
    candidates = np.concatenate([_autocorrelation_peaks(x, lo, n // min_periods)
                                 for x in (u - u.mean(), np.diff(u))])
    lags = sorted({int(c) + d for c in candidates
                   for d in range(-max(8, int(c) // 40), max(8, int(c) // 40) + 1)
                   if lo <= int(c) + d <= n // min_periods})
    for lag in lags:
        tail = u[n - lag:]
        if np.ptp(tail) <= tol * scale or \
                np.max(np.abs(u[n - 2 * lag:n - lag] - tail)) > tol * scale:
            continue
        start = n - 2 * lag
        while start - lag >= 0 and np.max(np.abs(u[start - lag:start] - tail)) <= tol * scale:
            start -= lag
        periods = (n - start) // lag
        if periods >= min_periods:
            return Periodicity(start, int(lag), int(periods))
    return None


REPEAT_TOLERANCE = 1e-3   # a measured input repeats: period-to-period RMS change ≤ this × its RMS


def repeating_part(periodic: Periodicity | None, inputs) -> Periodicity | None:
    """The part of a periodic stretch (found on the excitation) over which every other
    measured input repeats too, period to period within REPEAT_TOLERANCE of its RMS (their
    sensor noise is far below that): a carriage eased in from rest makes its first period
    differ, and the output's spread there is motion, not noise.  None when fewer than two
    periods are left."""
    if periodic is None:
        return None
    start, length, periods = periodic.start, periodic.length, periodic.periods
    for x in inputs:
        scale = float(np.sqrt(np.mean(x[start:start + periods * length] ** 2)))
        while periods >= 2:
            first, second = x[start:start + length], x[start + length:start + 2 * length]
            if np.sqrt(np.mean((second - first) ** 2)) <= REPEAT_TOLERANCE * scale:
                break
            start, periods = start + length, periods - 1
    return Periodicity(start, length, periods) if periods >= 2 else None


def _autocorrelation_peaks(x: np.ndarray, lo: int, hi: int, count: int = 20) -> np.ndarray:
    """The `count` highest local maxima of the unbiased autocorrelation of x at lags lo … hi."""
    n = x.shape[0]
    spec = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(spec * np.conj(spec))[:n]
    if ac[0] <= 0:
        return np.zeros(0, int)
    ac = ac / ac[0] * n / (n - np.arange(n) + 1e-300)   # unbiased: per overlapping sample
    seg = ac[lo:min(hi, n - 1) + 1]
    if seg.size < 3:
        return np.zeros(0, int)
    peaks = np.flatnonzero((seg[1:-1] > seg[:-2]) & (seg[1:-1] >= seg[2:])) + 1
    return peaks[np.argsort(-seg[peaks])][:count] + lo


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


FLOOR_DISAGREEMENT = 2.0   # ratio of the two floor estimates above which the report warns
SMOOTH_WINDOW = 11         # samples of the local polynomial of the smooth-fit floor
SMOOTH_ORDER = 6           # its order: follows a sinusoid of 10 samples per period
SPECTRUM_BANDS = 16        # bands of the upper half of the Welch spectrum (median level)
ACF_LAGS = 20              # lags of the noise autocorrelation kept for the whiteness test


@dataclass
class NoiseFloor:
    """Noise floor of one output: σ [its unit] from `method`, the integrated autocorrelation
    time τ_int [samples], the degrees of freedom of σ² (its relative variance is 2/dof), every
    estimate by name, the autocorrelation ρ_k of the noise at lags 0 … ACF_LAGS, and a warning
    (empty unless the estimates disagree)."""

    sigma: float
    method: str
    tau: float
    dof: float
    estimates: dict
    acf: np.ndarray
    warning: str = ''


def autocorrelation(r: np.ndarray, lags: int = ACF_LAGS) -> np.ndarray:
    """ρ_k = Σ r_n r_{n+k} / Σ r_n² of the mean-removed series, k = 0 … lags."""
    r = r - r.mean()
    var = float(r @ r)
    out = np.zeros(lags + 1)
    out[0] = 1.0
    if var <= 0.0:
        return out
    for k in range(1, min(lags, r.shape[0] - 1) + 1):
        out[k] = float(r[:-k] @ r[k:]) / var
    return out


def spectral_floor(y: np.ndarray) -> tuple[float, float]:
    """σ [unit of y] from the residual spectrum above the dynamics: the median level of
    SPECTRUM_BANDS contiguous bands of the Welch spectrum (Hann, ≥ 32 segments, Nyquist bin
    left out, the median over segments: robust to a step or spike in a few) between a quarter
    of the sampling rate and Nyquist, white noise assumed
    (one-sided PSD 2σ²·dt); and the degrees of freedom of σ²."""
    from scipy.signal import welch
    n = y.shape[0]
    nper = int(min(256, max(16, 2 ** int(np.log2(max(n // 16, 16))))))
    _, p = welch(y, fs=1.0, nperseg=nper, average='median')   # one-sided; white: 2σ²
    upper = p[p.size // 2:-1]
    bands = np.array_split(upper, min(SPECTRUM_BANDS, upper.size))
    sigma2 = float(np.median([np.mean(b) for b in bands])) / 2.0
    segments = max(1, 2 * n // nper - 1)
    return float(np.sqrt(max(sigma2, 0.0))), float(upper.size * segments)


def smooth_fit_floor(y: np.ndarray) -> float:
    """σ [unit of y] from the residual of a high-order local polynomial (Savitzky–Golay)."""
    from scipy.signal import savgol_coeffs, savgol_filter
    if y.shape[0] < 4 * SMOOTH_WINDOW:
        d = y[1:-1] - 0.5 * (y[:-2] + y[2:])
        return float(np.std(d) / np.sqrt(1.5))
    s0 = float(savgol_coeffs(SMOOTH_WINDOW, SMOOTH_ORDER)[SMOOTH_WINDOW // 2])
    r = y - savgol_filter(y, SMOOTH_WINDOW, SMOOTH_ORDER)
    mad = float(np.median(np.abs(r - np.median(r))))
    return 1.4826 * mad / np.sqrt(1.0 - s0)


def non_excited_lines_floor(y: np.ndarray, u: np.ndarray, periodic: Periodicity
                            ) -> float | None:
    """σ [unit of y] from the non-excited lines of the period-averaged output above three
    times the highest excited line (where no harmonic of a cubic nonlinearity falls); None
    when fewer than 16 such lines exist."""
    P, L = periodic.periods, periodic.length
    span = slice(periodic.start, periodic.start + P * L)
    ybar = y[span].reshape(P, L).mean(axis=0)
    U = np.abs(np.fft.rfft(u[span][:L] - u[span][:L].mean()))
    excited = np.flatnonzero(U > 1e-3 * max(U.max(), 1e-300))
    excited = excited[excited > 0]
    top = 3 * int(excited.max()) if excited.size else 0
    lines = np.arange(top + 1, L // 2)              # Nyquist left out
    lines = lines[U[lines] <= 1e-3 * max(U.max(), 1e-300)]
    if lines.size < 16:
        return None
    power = np.abs(np.fft.rfft(ybar)[lines]) ** 2
    return float(np.sqrt(P * np.median(power) / (np.log(2.0) * L)))


def quantisation_step(y: np.ndarray) -> float:
    """The step of a quantised record (encoder counts, ADC codes) [unit of y], or 0 when the
    values are not on a grid: the smallest gap between distinct values, if every gap is a
    whole multiple of it (to 1 %)."""
    values = np.unique(y[np.isfinite(y)])
    if values.size < 3:
        return 0.0
    gaps = np.diff(values)
    step = float(gaps.min())
    if step <= 0:
        return 0.0
    # a wide-ranging encoder has many distinct counts (a moving carriage sweeps θ over 40 000
    # of them in 10 000 samples), so the test is the grid, not how many values there are
    multiples = gaps / step
    return step if np.all(np.abs(multiples - np.round(multiples)) < 0.01) else 0.0


DWELL_WEIGHT = 400        # [samples] the most a run on one count weighs in the estimation cost


def dwell_weights(y: np.ndarray, weight: int = DWELL_WEIGHT) -> np.ndarray:
    """Weight of each sample of a quantised record: √(weight/N) over a run of N > `weight`
    samples on one value (a drum standing still under an encoder), 1 elsewhere, so that such
    a dwell weighs in a sum of squares as much as `weight` samples, however long it lasts.
    Its quantisation error is one value, held for the whole run: counted N times, a few long
    runs outweigh the motion (the fit follows where the plant happened to stick); counted
    once (1/√N) or as 50 samples, the positions it sticks at no longer tell enough of where
    the model sticks (docs/diagnosis_concealed_effects.md, sessions 19–20).  At 2^20 counts
    per turn, 400 samples on one count at 1 kHz is a speed below 1.5e-5 rad/s."""
    change = np.flatnonzero(y[1:] != y[:-1]) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [y.size]))
    weights = np.ones(y.size)
    long = ends - starts > weight
    for a, b in zip(starts[long], ends[long]):
        weights[a:b] = np.sqrt(weight / (b - a))
    return weights


QUANTISER_SMOOTH = 101     # samples of the local cubic that recovers a quantised signal's path
QUANTISER_MAX_LAG = 2000   # [samples] longest lag of a quantiser's error autocorrelation


def quantisation_autocorrelation(y: np.ndarray, step: float, lags: int) -> np.ndarray:
    """Autocorrelation ρ_k, k = 0 … lags − 1 (fewer when it falls below 0.05 first), of the
    error of a quantiser of `step` reading the signal behind the quantised record y.

    The error e = Q(x) − x is a sawtooth of the signal, with the phase of x against the grid
    unknown (uniform): E[e(t) e(t+k)] = σ²·B(frac(Δx/step)), Δx = x(t+k) − x(t), with
    B(u) = 1 − 6u(1 − u) (the sawtooth's autocorrelation).  A signal that dwells on one count
    keeps its error (ρ = 1); one that crosses many counts per sample has white error.  The
    path x is the record smoothed by a local cubic over QUANTISER_SMOOTH samples.  Where the
    error is known (test_diagnosis_fixed_carriage_encoder) τ_int = 1 + 2 Σ ρ_k is within 2.5×
    of the error's own; on the independent plant's fixed-carriage θ it is 1.1–3.9× that of
    the true path's formula, so θ's evidence is counted on the cautious side."""
    from scipy.signal import savgol_filter
    x = savgol_filter(y, QUANTISER_SMOOTH, 3) if y.size > 2 * QUANTISER_SMOOTH else y
    rho = [1.0]
    for k in range(1, min(lags, x.size // 4)):
        u = np.mod((x[k:] - x[:-k]) / step, 1.0)
        r = float(np.mean(1.0 - 6.0 * u * (1.0 - u)))
        if r < 0.05:
            break
        rho.append(r)
    return np.array(rho)


def period_spread(y: np.ndarray, periodic: Periodicity
                  ) -> tuple[float, np.ndarray, Periodicity]:
    """The spread σ of y [its unit] between the repeated periods of a periodic stretch (two
    or more), σ² = Σ_p Σ_n (y_p[n] − ȳ[n])² / (N_period (P − 1)), the first period left out
    when there are three or more (it holds the transient into the excitation); also one
    period's deviation from the mean scaled to σ (for its autocorrelation) and the periods
    used."""
    if periodic.periods >= 3:
        periodic = Periodicity(periodic.start + periodic.length, periodic.length,
                               periodic.periods - 1)
    P, L = periodic.periods, periodic.length
    seg = y[periodic.start:periodic.start + P * L]
    dev = seg.reshape(P, L) - seg.reshape(P, L).mean(axis=0)
    sigma = float(np.sqrt(np.sum(dev ** 2) / (L * (P - 1))))
    return sigma, dev[0] * np.sqrt(P / (P - 1)), periodic


def estimate_floor(y: np.ndarray, periodic: Periodicity | None,
                   u: np.ndarray | None = None) -> NoiseFloor:
    """Noise floor of a measured output by two methods (see the module text).  `u` is the
    input (its excited lines, for the periodic second estimate)."""
    if periodic is not None and periodic.periods >= 2:
        sigma, noise, periodic = period_spread(y, periodic)
        P, L = periodic.periods, periodic.length
        tau = integrated_autocorrelation(noise)
        method = f'repeated periods ({P} × {L} samples)'
        estimates = {method: sigma}
        second = non_excited_lines_floor(y, u, periodic) if u is not None else None
        if second is not None:
            estimates['non-excited lines of the period average'] = second
        else:
            estimates['high-order smooth fit (Savitzky–Golay residual)'] = smooth_fit_floor(y)
        dof = L * (P - 1) / tau
        acf = autocorrelation(noise)
    else:
        sigma, dof = spectral_floor(y)
        method = 'residual spectrum above the dynamics (Welch, fs/4 … fs/2, white noise)'
        estimates = {method: sigma,
                     'high-order smooth fit (Savitzky–Golay residual)': smooth_fit_floor(y)}
        tau, acf = 1.0, np.eye(1, ACF_LAGS + 1)[0]
    # a quantised record is never known better than its step: a settled plant read by an
    # encoder repeats the same counts every period, and its period spread is exactly zero.
    # The error follows the signal: white where it crosses many counts per sample, one value
    # for as long as it dwells on a count (a fixed carriage's θ spends most samples so)
    step = quantisation_step(y)
    if step > 0:
        estimates['quantisation (step / √12)'] = step / np.sqrt(12.0)
        if sigma < step / np.sqrt(12.0):
            sigma, method = step / np.sqrt(12.0), 'quantisation (step / √12)'
            rho = quantisation_autocorrelation(y, step, QUANTISER_MAX_LAG)
            tau = float(1.0 + 2.0 * np.sum(rho[1:]))
            acf = np.zeros(ACF_LAGS + 1)
            acf[:min(rho.size, ACF_LAGS + 1)] = rho[:ACF_LAGS + 1]
            dof = float(y.size)
    return with_warning(NoiseFloor(max(sigma, 1e-300), method, tau, dof, estimates, acf))


def with_warning(floor: NoiseFloor) -> NoiseFloor:
    """Set the warning when the largest and smallest estimates differ by > FLOOR_DISAGREEMENT."""
    values = [v for v in floor.estimates.values() if v > 0]
    if values and max(values) > FLOOR_DISAGREEMENT * min(values):
        floor.warning = ('noise floor estimates disagree by more than '
                         f'{FLOOR_DISAGREEMENT:g}×: ' +
                         ', '.join(f'{k} {v:.4g}' for k, v in floor.estimates.items()) +
                         f'; using {floor.method}')
    return floor


def noise_floor(y: np.ndarray, periodic: Periodicity | None,
                u: np.ndarray | None = None) -> tuple[float, str, float]:
    """Noise floor σ of a measured output [its unit], how it was found, and τ_int of it."""
    floor = estimate_floor(y, periodic, u)
    return floor.sigma, floor.method, floor.tau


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
