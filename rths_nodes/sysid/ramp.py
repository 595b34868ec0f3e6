"""Static stiffness from a torque-ramp test (paper §4, Fig. 4).

The line deformation is x = r·θ (drum radius × encoder angle).  A line that starts slack or
lightly pretensioned first straightens (the toe: stiffness rising from zero), then behaves as a
linear spring.  The toe's end is found automatically and f_out = k (x − x0) is fitted after it.

Toe detection.  For candidate start points x_b (a grid over the lower part of the x range),
fit f = a + b x + c (x − x̄)² to every sample with x ≥ x_b.  While the window still contains part
of the toe, the curvature c is significant; the toe ends at the smallest x_b from which c stays
insignificant (|t_c| < `t_critical`) for this and every later candidate.  This needs no model of
the toe's shape and adapts to the noise level.  If the curve is curved everywhere the least
curved window is used and the report says so.

Uncertainty.  Standard errors of k and x0 are the least-squares ones, inflated for residual
autocorrelation (effective sample size from the residuals' integrated autocorrelation).
"""
from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np

from rths_nodes.bench_io import BenchRecording, RecordingError

logger = logging.getLogger(__name__)


@dataclass
class RampFit:
    """Result of a ramp fit.  Units: k [N/m], x0 [m], forces [N]."""

    path: str
    k: float
    x0: float
    rmse: float
    se_k: float
    se_x0: float
    correlation_k_x0: float
    toe_end_x: float          # deformation where the linear region starts [m]
    toe_end_force: float      # load-cell force there [N]
    toe_found: bool           # False: the curve is curved throughout (least curved window used)
    n_fit: int                # samples in the linear fit [-]
    n_total: int
    autocorrelation_inflation: float  # factor applied to the white-noise standard errors [-]
    pulley_radius: float      # r used for x = r·θ [m]

    def as_dict(self) -> dict:
        return asdict(self)


def deformation(rec: BenchRecording, pulley_radius: float) -> np.ndarray:
    """Line deformation x = r·θ [m] from the encoder column; refuses a ramp without one."""
    if rec.theta is None:
        raise RecordingError(rec.path, 'the ramp fit needs the motor encoder angle (x = r·θ)',
                             1, 'theta')
    return pulley_radius * rec.theta


def autocorrelation_inflation(residual: np.ndarray, max_lag: int = 2000) -> float:
    """Variance inflation 1 + 2 Σ ρ_k of a mean estimated from correlated residuals [-].

    The sum runs over lags until the autocorrelation first drops below zero (initial positive
    sequence), so white residuals give ≈ 1.
    """
    e = residual - residual.mean()
    n = e.shape[0]
    if n < 8:
        return 1.0
    m = min(max_lag, n // 4)
    spec = np.fft.rfft(e, 2 * n)
    acf = np.fft.irfft(spec * np.conj(spec))[:m + 1]
    acf = acf / acf[0]
    total = 0.0
    for k in range(1, m + 1):
        if acf[k] <= 0.0:
            break
        total += acf[k]
    return float(1.0 + 2.0 * total)


def _curvature_t(x: np.ndarray, f: np.ndarray) -> float:
    """t-statistic of the quadratic coefficient of a parabola fit to (x, f)."""
    xc = x - x.mean()
    scale = np.abs(xc).max()
    if scale == 0.0 or x.shape[0] < 10:
        return np.inf
    u = xc / scale
    a = np.column_stack([np.ones_like(u), u, u * u])
    coef, *_ = np.linalg.lstsq(a, f, rcond=None)
    res = f - a @ coef
    dof = max(x.shape[0] - 3, 1)
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.inv(a.T @ a)
    return float(coef[2] / np.sqrt(cov[2, 2])) if cov[2, 2] > 0 else np.inf


def fit_ramp(rec: BenchRecording, pulley_radius: float, candidates: int = 60,
             search_fraction: float = 0.7, t_critical: float = 3.0) -> RampFit:
    """Find the toe's end and fit f_out = k (x − x0) after it.

    pulley_radius r [m]; candidates: number of trial start points, spread over the lowest
    search_fraction of the deformation range; t_critical: curvature significance [-].
    """
    x = deformation(rec, pulley_radius)
    f = rec.f_out
    span = x.max() - x.min()
    if span <= 0.0:
        raise RecordingError(rec.path, 'the encoder angle never changes: not a ramp test',
                             2, 'theta')
    starts = x.min() + span * search_fraction * np.linspace(0.0, 1.0, candidates)
    t_values = np.array([abs(_curvature_t(x[x >= xb], f[x >= xb])) for xb in starts])
    ok = t_values < t_critical
    # smallest start from which every later candidate is also linear
    tail_ok = np.flip(np.logical_and.accumulate(np.flip(ok)))
    found = bool(tail_ok.any())
    if found:
        i = int(np.argmax(tail_ok))
    else:
        i = int(np.argmin(t_values))
        logger.warning('%s: no linear region found (curvature significant everywhere); using '
                       'the least curved window from x = %.4g m', rec.path, starts[i])
    mask = x >= starts[i]
    xs, fs = x[mask], f[mask]
    a = np.column_stack([xs, np.ones_like(xs)])
    (k, c), *_ = np.linalg.lstsq(a, fs, rcond=None)
    res = fs - a @ np.array([k, c])
    n = xs.shape[0]
    rmse = float(np.sqrt(np.mean(res ** 2)))
    s2 = float(res @ res) / max(n - 2, 1)
    inflation = autocorrelation_inflation(res)
    cov_kc = s2 * inflation * np.linalg.inv(a.T @ a)
    x0 = -c / k
    # x0 = −c/k: delta method
    grad = np.array([[1.0, 0.0], [c / k ** 2, -1.0 / k]])
    cov = grad @ cov_kc @ grad.T
    se_k, se_x0 = float(np.sqrt(cov[0, 0])), float(np.sqrt(cov[1, 1]))
    corr = float(cov[0, 1] / (se_k * se_x0)) if se_k > 0 and se_x0 > 0 else 0.0
    toe_force = float(np.median(f[np.argsort(np.abs(x - starts[i]))[:20]]))
    fit = RampFit(rec.path, float(k), float(x0), rmse, se_k, se_x0, corr, float(starts[i]),
                  toe_force, found, int(n), int(x.shape[0]), inflation, float(pulley_radius))
    logger.info('%s: k = %.5g ± %.2g N/m, x0 = %.5g m, RMSE %.4g N (toe ends at x = %.4g m, '
                'f = %.4g N)', rec.path, fit.k, fit.se_k, fit.x0, fit.rmse, fit.toe_end_x,
                fit.toe_end_force)
    return fit
