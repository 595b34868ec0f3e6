"""Does Eq. 3 fit these recordings?  The model-form tests `rths sysid fit` runs after the fit.

On the load-cell residual e = f_pred − f_out (after the warm-up, load-cell zero removed; on
the held-out recordings when there are any):

  - residual ÷ noise floor.  The floor is the load-cell noise estimated without the model, by
    two methods: the spread between repeated periods of a periodic excitation (when the
    command repeats exactly; over the periods in which the carriage repeats too), the white
    level of the output's spectrum above the dynamics (Welch, mean over 0.5–0.95 × Nyquist),
    and a high-order local polynomial fit
    (Savitzky–Golay, its residual variance corrected for the fit's own share).  The floor is
    the periods' estimate when there is one, else the smaller of the other two (signal that
    leaks in only raises them); each is reported, with a warning when they differ by more than
    DISAGREEMENT.  Test: RMS(e) ≤ RATIO_LIMIT × floor.
  - whiteness: Ljung–Box portmanteau Q = n(n+2) Σ_{k=1..LAGS} ρ_k²/(n−k) ~ χ²(LAGS), at LEVEL.
  - input cross-correlation: r_k = corr(e_t, u_{t−k}) for k = 1..LAGS (lag 0 left out: a
    feedback controller's torque answers the same sample's load-cell noise); under a white e
    independent of u, n·rᵀR_u⁻¹r ~ χ²(rank R_u), R_u the input's autocorrelation (Toeplitz).

Failing any of them, the model form is inadequate: the estimates absorb what Eq. 3 leaves out
and their standard errors, conditional on the form, understate the error.
"""
from __future__ import annotations

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter, welch
from scipy.stats import chi2

from rths_nodes.diagnosis.locate import Periodicity
from rths_nodes.sysid.greybox import SYMBOLS, simulate_recording
from rths_nodes.sysid.periods import periodic_part

LEVEL = 0.01            # significance level of the whiteness and cross-correlation tests [-]
LAGS = 25               # lags of both tests [samples]
RATIO_LIMIT = 1.1       # residual RMS / noise floor above which the form fails [-]
DISAGREEMENT = 2.0      # floor estimates further apart than this factor are warned about [-]
SMOOTH_WINDOW = 15      # Savitzky–Golay window [samples] ...
SMOOTH_ORDER = 6        # ... and polynomial order
TRUST_RSE = 0.025       # a parameter is trusted to 5 % when 2 SE are within 5 % [-]


def floor_from_periods(y: np.ndarray, part: Periodicity) -> float:
    """Noise std [output unit] from the spread of y between the periods of `part`."""
    m, period = part.periods, part.length
    y = y[part.start:part.start + m * period].reshape(m, period)
    return float(np.sqrt(np.sum((y - y.mean(axis=0)) ** 2) / (period * (m - 1))))


def floor_from_spectrum(y: np.ndarray, dt: float) -> float:
    """Noise std from the white level of y's spectrum over 0.5–0.95 × Nyquist."""
    f, psd = welch(y, fs=1.0 / dt, nperseg=min(y.shape[0], 1024), detrend='linear')
    band = (f >= 0.25 / dt) & (f <= 0.475 / dt)
    return float(np.sqrt(np.mean(psd[band]) * 0.5 / dt))


def floor_from_smooth_fit(y: np.ndarray) -> float:
    """Noise std from a local polynomial fit: E[r²] = σ²(1 − h₀) for its centre weight h₀."""
    h0 = savgol_coeffs(SMOOTH_WINDOW, SMOOTH_ORDER)[SMOOTH_WINDOW // 2]
    r = y - savgol_filter(y, SMOOTH_WINDOW, SMOOTH_ORDER)
    core = r[SMOOTH_WINDOW:-SMOOTH_WINDOW]
    return float(np.sqrt(np.mean(core ** 2) / (1.0 - h0)))


def noise_floor(recordings, warmup: float) -> dict:
    """Load-cell noise floor [N] of the recordings by every method that applies."""
    per, spec, smooth = [], [], []
    for rec in recordings:
        start = int(np.ceil(warmup / rec.dt - 1e-9))
        part = periodic_part(rec, start)
        if part is not None:
            per.append(floor_from_periods(rec.f_out, part))
        spec.append(floor_from_spectrum(rec.f_out[start:], rec.dt))
        smooth.append(floor_from_smooth_fit(rec.f_out[start:]))

    def rms(values):
        return float(np.sqrt(np.mean(np.square(values)))) if values else None
    out = {'repeated_periods': rms(per), 'spectrum_above_dynamics': rms(spec),
           'smooth_fit': rms(smooth)}
    found = [v for v in out.values() if v is not None]
    out['floor'] = out['repeated_periods'] if per else min(found)
    out['method'] = 'repeated_periods' if per else min(
        ('spectrum_above_dynamics', 'smooth_fit'), key=lambda k: out[k])
    spread = max(found) / min(found) if min(found) > 0 else float('inf')
    out['warning'] = (f'noise-floor estimates differ by {spread:.2g}× (more than '
                      f'{DISAGREEMENT:g}×): ' + ', '.join(f'{k} {v:.3g} N' for k, v in
                                                          out.items() if k in
                                                          ('repeated_periods',
                                                           'spectrum_above_dynamics',
                                                           'smooth_fit') and v is not None)
                      ) if spread > DISAGREEMENT else None
    return out


def ljung_box(e: np.ndarray, lags: int) -> float:
    """Ljung–Box Q statistic of e over lags 1..lags."""
    d = e - e.mean()
    n = d.shape[0]
    acf = np.array([np.dot(d[k:], d[:-k]) for k in range(1, lags + 1)]) / np.dot(d, d)
    return float(n * (n + 2) * np.sum(acf ** 2 / (n - np.arange(1, lags + 1))))


def cross_correlation(e: np.ndarray, u: np.ndarray, lags: int) -> tuple[float, int, float]:
    """(statistic n·rᵀR_u⁺r, its degrees of freedom, largest |r_k|) for lags 1..lags."""
    de, du = e - e.mean(), u - u.mean()
    n = de.shape[0]
    norm = np.linalg.norm(de) * np.linalg.norm(du)
    if norm == 0.0:
        return 0.0, 0, 0.0
    r = np.array([np.dot(de[k:], du[:-k]) for k in range(1, lags + 1)]) / norm
    rho = np.array([np.dot(du[k:], du[:n - k]) for k in range(lags)]) / np.dot(du, du)
    toeplitz = rho[np.abs(np.subtract.outer(np.arange(lags), np.arange(lags)))]
    w, v = np.linalg.eigh(toeplitz)
    keep = w > 1e-10 * w.max()
    proj = v[:, keep].T @ r
    return float(n * np.sum(proj ** 2 / w[keep])), int(keep.sum()), float(np.max(np.abs(r)))


def residuals(params, rec, substeps: int, warmup: float) -> np.ndarray:
    """Load-cell residual f_pred − f_out [N] after the warm-up, its mean removed."""
    _, _, f_pred = simulate_recording(params, rec, substeps)
    keep = slice(int(np.ceil(warmup / rec.dt - 1e-9)), None)
    e = f_pred[keep] - rec.f_out[keep]
    return e - e.mean()


def assess_form(result, recordings, options, held_out=False) -> dict:
    """Model-form tests (module docstring) for a GreyBoxResult on `recordings`."""
    floor = noise_floor(recordings, options.warmup)
    errs = [residuals(result.params, rec, options.substeps, options.warmup)
            for rec in recordings]
    rms = float(np.sqrt(np.mean(np.concatenate(errs) ** 2)))
    ratio = rms / floor['floor'] if floor['floor'] > 0 else float('inf')
    q = sum(ljung_box(e, LAGS) for e in errs)
    q_dof = LAGS * len(errs)
    cross = [cross_correlation(e, rec.tau_in[-e.shape[0]:], LAGS)
             for e, rec in zip(errs, recordings)]
    s, s_dof = sum(c[0] for c in cross), sum(c[1] for c in cross)
    tests = {
        'residual_to_floor': {'rms_residual': rms, 'floor': floor['floor'], 'ratio': ratio,
                              'limit': RATIO_LIMIT, 'passed': bool(ratio <= RATIO_LIMIT)},
        'whiteness': {'test': f'Ljung-Box, lags 1..{LAGS}', 'Q': q, 'dof': q_dof,
                      'p_value': float(chi2.sf(q, q_dof)), 'level': LEVEL},
        'input_cross_correlation': {'test': f'n r^T R_u^-1 r, input leading by 1..{LAGS}',
                                    'S': s, 'dof': s_dof, 'level': LEVEL,
                                    'max_abs_r': max(c[2] for c in cross),
                                    'p_value': float(chi2.sf(s, s_dof)) if s_dof else 1.0},
    }
    for key in ('whiteness', 'input_cross_correlation'):
        tests[key]['passed'] = bool(tests[key]['p_value'] >= LEVEL)
    last = result.rounds[-1] if result.rounds else {}
    tests['converged'] = {'rounds': len(result.rounds), 'passed': bool(result.converged),
                          'last_relative_change': last.get('max_relative_change'),
                          'at_bound': last.get('at_bound', [])}
    adequate = all(t['passed'] for t in tests.values())
    failed = [_failure(k, t) for k, t in tests.items() if not t['passed']]
    return {'data': 'validation' if held_out else 'fit', 'noise_floor': floor, 'tests': tests,
            'adequate': adequate, 'failed': failed,
            'trust': trust(result, adequate, failed),
            'verdict': 'adequate' if adequate else 'inadequate'}


def _failure(key: str, t: dict) -> str:
    if key == 'residual_to_floor':
        return f'residual {t["ratio"]:.3g}× the noise floor (limit {t["limit"]:g}×)'
    if key == 'converged':
        moving = ', '.join(SYMBOLS[n] for n in t['at_bound']) or 'estimates'
        return (f'the fit did not converge in {t["rounds"]} rounds ({moving} still moving, '
                f'by {100 * (t["last_relative_change"] or 0.0):.2g} % in the last): the '
                f'estimates are not at the optimum')
    if key == 'whiteness':
        return f'residual not white (Ljung-Box Q = {t["Q"]:.4g}, p = {t["p_value"]:.2g})'
    return (f'residual correlated with the past input (S = {t["S"]:.4g} on {t["dof"]} dof, '
            f'p = {t["p_value"]:.2g})')


def trust(result, adequate: bool, failed: list[str]) -> dict:
    """Per estimated parameter: trusted to 5 % or why not.  Its uncertainty counts both the
    standard error and what a HELD_DOUBT error in the parameter it depends on most among those
    held would move it (GreyBoxResult.held_sensitivity): rse·√(1 + shift²)."""
    from rths_nodes.sysid.greybox import HELD_DOUBT
    out = {}
    for n in result.free:
        value = getattr(result.params, n)
        rse = result.se_corrected[n] / abs(value) if value else float('inf')
        sym = SYMBOLS[n]
        shifts = {h: s[n] for h, s in result.held_sensitivity.items() if n in s}
        worst = max(shifts, key=lambda h: abs(shifts[h]), default=None)
        shift = abs(shifts[worst]) if worst else 0.0
        total = rse * np.sqrt(1.0 + shift ** 2)
        if not result.converged:
            out[n] = f'cannot trust {sym}: the fit did not converge'
        elif not adequate:
            out[n] = (f'cannot trust {sym}: the model form fails ({"; ".join(failed)}), so '
                      f'{sym} absorbs what Eq. 3 leaves out and its standard error '
                      f'({100 * rse:.2g} %) is conditional on the form')
        elif total > TRUST_RSE and shift > 1.0:
            out[n] = (f'cannot trust {sym} to 5 %: it depends on {SYMBOLS[worst]}, held at '
                      f'{getattr(result.params, worst):.4g}, not estimated; a '
                      f'{100 * HELD_DOUBT:g} % error there moves {sym} by {shift:.2g} SE '
                      f'({100 * shift * rse:.2g} %; estimate {SYMBOLS[worst]} too'
                      + (', --free-inertia' if worst == 'inertia' else '') + ', or measure it)')
        elif total > TRUST_RSE:
            out[n] = (f'cannot trust {sym} to 5 %: the data determine it only to '
                      f'{100 * rse:.2g} % (1 SE)')
        else:
            out[n] = (f'trusted: {sym} within {200 * total:.2g} % (2 SE, with a '
                      f'{100 * HELD_DOUBT:g} % doubt in the held parameters)')
    for n in result.held:
        out[n] = f'cannot trust {SYMBOLS[n]}: not identifiable here, held at the prior value'
    return out


def summary_lines(form: dict) -> list[str]:
    """The printed lines of the model-form check."""
    t = form['tests']
    f = form['noise_floor']
    methods = ', '.join(f'{k.replace("_", " ")} {v:.3g} N' for k, v in f.items()
                        if k in ('repeated_periods', 'spectrum_above_dynamics', 'smooth_fit')
                        and v is not None)
    fit = t['residual_to_floor']
    lines = [f'model form ({form["data"]} data): residual {fit["rms_residual"]:.4g}'
             f' N = {fit["ratio"]:.3g}× the noise floor '
             f'{f["floor"]:.3g} N ({methods}); whiteness p = {t["whiteness"]["p_value"]:.2g}; '
             f'input cross-correlation p = {t["input_cross_correlation"]["p_value"]:.2g} '
             f'(level {LEVEL:g})']
    if f['warning']:
        lines.append('warning: ' + f['warning'])
    if form['adequate']:
        lines.append('model form adequate: Eq. 3 explains the data to the noise floor')
    elif all(t[k]['passed'] for k in t if k != 'converged'):
        lines.append('FIT DID NOT CONVERGE: ' + '; '.join(form['failed']) + '. Nothing here '
                     'says whether Eq. 3 fits: rerun with more --max-rounds, or with more '
                     '--grid-points to start nearer.')
    else:       # a wrong form often keeps the estimates (and output weights) from settling
        lines.append('MODEL FORM INADEQUATE: ' + '; '.join(form['failed']) + '. The standard '
                     'errors above are conditional on Eq. 3 being the right form and '
                     'understate the real error; run `rths diagnose` on these recordings to '
                     'locate and name the missing physics.')
    lines += [f'  {v}' for v in form['trust'].values() if not v.startswith('trusted')]
    return lines
