"""Accuracy metrics of a hybrid test: how well one signal tracks another.

The evaluation criteria of the virtual RTHS benchmark (Silva, Gomez, Maghareh, Dyke & Spencer,
Mechanical Systems and Signal Processing 2020), for a reference signal r (the command, or a
monolithic reference solution) and the signal y that should follow it, sampled every dt:

    J1  time delay [s]: the lag of the peak of the cross-correlation of y with r, refined
        between samples by a parabola through the peak and its two neighbours; > 0 when y
        lags r.
    J2  normalised RMS error [%]: 100 · RMS(y − r) / RMS(r − r̄).
    J3  normalised peak error [%]: 100 · max|y − r| / max|r − r̄|.

The benchmark's signals swing about zero; a line force swings about its pretension, whose
size would hide any error (0.4 % of a 230 N pretension is 1 N).  So J2 and J3 are normalised
by the reference's dynamic part, r − r̄ (r̄ its mean): the benchmark's definition wherever
r̄ = 0, and the same meaning for a force about a pretension or a motion about an offset.

and the tracking indicator of Mercan & Ricles (2007): the area the synchronisation-subspace
curve (y against r) encloses, accumulated sample by sample with the trapezoidal rule,

    A_k  = A_{k−1}  + ½ (y_k + y_{k−1}) (r_k − r_{k−1})
    TA_k = TA_{k−1} + ½ (r_k + r_{k−1}) (y_k − y_{k−1})
    TI_k = ½ (TA_k − A_k)                 [unit of r × unit of y]

signed so that it grows while y lags r and falls while it leads (for y = sin(ωt − φ) against
r = sin ωt it gains π sin φ per period, the area of the ellipse).  Also the significant response
(4 standard deviations) and Welch spectra, for comparing responses.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy import signal as sps


def _pair(reference, measured) -> tuple[np.ndarray, np.ndarray]:
    r = np.asarray(reference, dtype=float)
    y = np.asarray(measured, dtype=float)
    if r.shape != y.shape or r.ndim != 1:
        raise ValueError(f'signals must be 1-D and the same length, got {r.shape} and '
                         f'{y.shape}')
    if r.size < 3:
        raise ValueError(f'signals need at least 3 samples, got {r.size}')
    if not (np.isfinite(r).all() and np.isfinite(y).all()):
        raise ValueError('signals must be finite')
    return r, y


def time_delay(reference, measured, dt: float, max_delay: float | None = None) -> float:
    """J1 [s]: delay of `measured` behind `reference` from the cross-correlation peak
    (means removed), searched within ±max_delay [s] (default: a quarter of the record),
    interpolated between samples by a parabola."""
    r, y = _pair(reference, measured)
    r, y = r - r.mean(), y - y.mean()
    n = r.size
    corr = sps.correlate(y, r, mode='full', method='fft')      # lag k at index n − 1 + k
    lags = np.arange(-(n - 1), n)
    limit = n // 4 if max_delay is None else int(np.ceil(max_delay / dt))
    window = np.abs(lags) <= max(limit, 1)
    i = int(np.flatnonzero(window)[np.argmax(corr[window])])
    shift = 0.0
    if 0 < i < corr.size - 1:
        a, b, c = corr[i - 1], corr[i], corr[i + 1]
        curvature = a - 2.0 * b + c
        if curvature < 0:
            shift = 0.5 * (a - c) / curvature
    return float((lags[i] + shift) * dt)


def _dynamic_part(r: np.ndarray, figure: str) -> np.ndarray:
    swing = r - r.mean()
    if not np.any(swing):
        raise ValueError(f'the reference is constant: {figure} is undefined')
    return swing


def nrms_error(reference, measured) -> float:
    """J2 [%]: RMS of the error over the RMS of the reference's dynamic part."""
    r, y = _pair(reference, measured)
    scale = np.sqrt(np.mean(_dynamic_part(r, 'J2') ** 2))
    return float(100.0 * np.sqrt(np.mean((y - r) ** 2)) / scale)


def peak_error(reference, measured) -> float:
    """J3 [%]: largest error over the largest swing of the reference about its mean."""
    r, y = _pair(reference, measured)
    scale = np.max(np.abs(_dynamic_part(r, 'J3')))
    return float(100.0 * np.max(np.abs(y - r)) / scale)


def tracking_indicator(reference, measured) -> np.ndarray:
    """Mercan & Ricles' tracking indicator TI_k for every sample (TI_0 = 0)
    [unit of reference × unit of measured]."""
    r, y = _pair(reference, measured)
    area = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(r))])
    transposed = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(y))])
    return 0.5 * (transposed - area)


def significant_response(x) -> float:
    """4 standard deviations of x [unit of x] (the significant wave height's definition)."""
    return float(4.0 * np.std(np.asarray(x, dtype=float)))


def spectrum(x, dt: float, segment: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch power spectral density of x: frequencies [Hz] and PSD [unit²/Hz];
    Hann segments of `segment` s (default: an eighth of the record), half overlapping."""
    x = np.asarray(x, dtype=float)
    nper = x.size // 8 if segment is None else int(round(segment / dt))
    return sps.welch(x - x.mean(), fs=1.0 / dt, nperseg=max(min(nper, x.size), 8))


@dataclass
class Tracking:
    """J1–J3 and the final tracking indicator of one signal against its reference."""

    j1_delay_ms: float
    j2_nrms_percent: float
    j3_peak_percent: float
    tracking_indicator_final: float
    samples: int

    def as_dict(self) -> dict:
        return asdict(self)


def tracking(reference, measured, dt: float, max_delay: float | None = None) -> Tracking:
    """Every tracking figure of `measured` against `reference`, sampled every dt [s]."""
    r, y = _pair(reference, measured)
    return Tracking(1e3 * time_delay(r, y, dt, max_delay), nrms_error(r, y), peak_error(r, y),
                    float(tracking_indicator(r, y)[-1]), int(r.size))
