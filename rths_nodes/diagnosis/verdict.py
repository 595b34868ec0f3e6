"""Is the final held-out residual at the noise floor?  And, if not, how much of it could a
generic black-box term explain?

Floor test, per output o over its held-out series (residual z = (measured − model)/σ):

  level        mean z² against F(n_eff, dof_floor) (held-out samples n_eff = Σ n_s/τ_int,s;
               dof_floor the degrees of freedom of σ²): passes if P(F ≥ mean z²) ≥ ALPHA_EACH
               or RMS(z) ≤ FLOOR_TOLERANCE (the accuracy to which a floor can be known);
  whiteness    portmanteau (Ljung–Box form) on the residual autocorrelation at lags 1 … K
               minus that of the noise itself (the floor's ρ_k), Q = Σ_s n_eff,s Σ_k
               (ρ̂_k − ρ_k)², against χ²(K·series); passes if p ≥ ALPHA_EACH or the slow
               structure it shows, mean_k (ρ̂_k − ρ_k), is at most TOLERANCE_SHARE of the
               residual power;
  input        cross-correlation of z with the mean-removed input at lags −K … K, the largest
               |ρ̂| times √n_eff as a normal deviate, Bonferroni over the lags; passes if p ≥
               ALPHA_EACH or max |ρ̂| ≤ √TOLERANCE_SHARE.
An output whose floor is its quantisation step (step/√12, an encoder read with no noise
above its resolution) is at the floor when its level passes: the error of a quantiser that
follows a slow signal is a sawtooth, correlated over many samples and with the input.  Its
autocorrelation (locate.quantisation_autocorrelation) is known only as well as the smoothed
record places the signal within a count, and its correlation with the input not at all, so
the whiteness and input tests are reported, marked `quantisation_limited`, and not used.
TOLERANCE_SHARE = 1 − 1/FLOOR_TOLERANCE²: a structured part that raises the RMS by no more
than the level tolerance; both shares are taken against the floor's power (the residual's own
share times its mean square), so a residual far below the floor passes.
ALPHA_EACH = ALPHA/(3·outputs).  At the floor = every test passes for every output.

Black-box augmentation of the residual: a linear-in-parameters NFIR polynomial, the monomials
of degree ≤ 3 in the normalised position, velocity and input (as the family's regressors name
them) at lags 0, 1, 4, 16, 64, 256 samples, fitted per output by ridge-regularised least squares on
the estimation residual and applied unchanged to the held-out residual.  It reports the share
of the held-out mean square it removes, the share of the excess above the floor, and the
held-out residual ÷ floor after it; the variable whose columns matter most (held-out share lost
when they are left out) says which experiment would tell the effect from the closest library
mechanism.
"""
from __future__ import annotations

import logging

import numpy as np
from scipy import stats

from rths_nodes.diagnosis.locate import ACF_LAGS, autocorrelation

logger = logging.getLogger(__name__)

ALPHA = 0.01
FLOOR_TOLERANCE = 1.1
TOLERANCE_SHARE = 1.0 - 1.0 / FLOOR_TOLERANCE ** 2
LAGS = (0, 1, 4, 16, 64, 256)      # [samples]
RIDGE = 1e-6                       # relative ridge on the normal equations
VARIABLES = ('position', 'velocity', 'input')

EXPERIMENT = {
    'velocity': 'constant-velocity steps at several speeds in both directions (a friction '
                'map against speed)',
    'position': 'a slow quasi-static sweep of the position in both directions (hysteresis, '
                'play or a stiffness map against position)',
    'input': 'input steps of increasing size with the load held (a static input map)',
    'memory': 'a multisine over a wider band than the recordings (dynamics with memory)',
}


def floor_test(series: dict, floors: dict, inputs: dict, outputs: list[str]) -> dict:
    """series {(dataset, output): z}, floors {(dataset, output): NoiseFloor},
    inputs {dataset: u}.  Returns {output: result} and 'at_floor'."""
    alpha = ALPHA / (3 * max(len(outputs), 1))
    result = {}
    for out in outputs:
        keys = [k for k in series if k[1] == out]
        if not keys:
            continue
        z = np.concatenate([series[k] for k in keys])
        n_eff = sum(series[k].size / floors[k].tau for k in keys)
        dof = min(floors[k].dof for k in keys)
        ms = float(np.mean(z ** 2))
        p_level = float(stats.f.sf(ms, max(n_eff, 1.0), max(dof, 1.0)))
        level = {'residual_over_floor': float(np.sqrt(ms)), 'p': p_level,
                 'passes': bool(p_level >= alpha or np.sqrt(ms) <= FLOOR_TOLERANCE)}
        q, dof_q, excess = 0.0, 0, []
        xmax, p_x = 0.0, 1.0
        for k in keys:
            zk = series[k]
            rho = autocorrelation(zk, ACF_LAGS)[1:]
            rho0 = floors[k].acf[1:rho.size + 1]
            ne = zk.size / floors[k].tau
            q += ne * float(np.sum((rho - rho0) ** 2))
            dof_q += rho.size
            excess.append(float(np.mean(rho - rho0)))
            u = inputs[k[0]]
            x, p = _input_correlation(zk, u, ne)
            if x > xmax:
                xmax = x
            p_x = min(p_x, p * len(keys))
        p_white = float(stats.chi2.sf(q, max(dof_q, 1)))
        share = max(excess) if excess else 0.0
        # structure is measured against the floor's power: a correlated part of a residual
        # far below the floor (ms ≪ 1) is no evidence of missing physics
        white = {'statistic': q, 'dof': dof_q, 'p': p_white, 'slow_structure_share': share,
                 'passes': bool(p_white >= alpha or share * ms <= TOLERANCE_SHARE)}
        cross = {'max_abs_correlation': xmax, 'p': min(p_x, 1.0),
                 'passes': bool(p_x >= alpha or xmax * np.sqrt(ms) <= np.sqrt(TOLERANCE_SHARE))}
        quantised = all(floors[k].method.startswith('quantisation') for k in keys)
        structure = white['passes'] and cross['passes']
        result[out] = {'level': level, 'whiteness': white, 'input_correlation': cross,
                       'quantisation_limited': quantised,
                       'at_floor': bool(level['passes'] and (structure or quantised))}
    return {'outputs': result, 'alpha_each': alpha, 'floor_tolerance': FLOOR_TOLERANCE,
            'at_floor': bool(result) and all(r['at_floor'] for r in result.values())}


def _input_correlation(z: np.ndarray, u: np.ndarray, n_eff: float) -> tuple[float, float]:
    """Largest |cross-correlation| of z with the input at lags −K … K and its p-value."""
    a = z - z.mean()
    b = u - u.mean()
    den = np.sqrt(float(a @ a) * float(b @ b))
    if den <= 0:
        return 0.0, 1.0
    n = a.size
    best = 0.0
    for k in range(-ACF_LAGS, ACF_LAGS + 1):
        c = float(a[max(k, 0):n + min(k, 0)] @ b[max(-k, 0):n - max(k, 0)]) / den
        best = max(best, abs(c))
    p = float(min(1.0, (2 * ACF_LAGS + 1) * 2 * stats.norm.sf(best * np.sqrt(n_eff))))
    return best, p


def _features(regressors: dict, variables: tuple[str, ...], scales: dict) -> np.ndarray:
    """Columns of the NFIR polynomial for one dataset (constant first)."""
    base = []
    for v in variables:
        x = regressors[v]
        mu, sd = scales[v]
        base.append((x - mu) / sd)
    monomials = []
    k = len(base)
    for i in range(k):
        monomials.append(base[i])
        for j in range(i, k):
            monomials.append(base[i] * base[j])
            for m in range(j, k):
                monomials.append(base[i] * base[j] * base[m])
    n = base[0].shape[0] if base else 0
    cols = [np.ones(n)]
    for lag in LAGS:
        for x in monomials:
            cols.append(np.concatenate([np.full(lag, x[0]), x[:n - lag]]) if lag else x)
    return np.column_stack(cols)


def _variable_names(regressors: dict) -> dict[str, str]:
    """{generic variable: the family's regressor name} for position, velocity, input."""
    out = {}
    for v in VARIABLES:
        for name in regressors:
            if name.startswith(v):
                out[v] = name
                break
    return out


def black_box(est: list, val: list, outputs: list[str]) -> dict | None:
    """est/val: [(dataset name, regressors, {output: z})].  Returns the held-out share per
    output, the residual ÷ floor after it, and the dominant variable."""
    if not est or not val:
        return None
    names = _variable_names(est[0][1])
    if not names:
        return None
    scales = {}
    for v, name in names.items():
        x = np.concatenate([r[name] for _, r, _ in est])
        scales[name] = (float(x.mean()), float(x.std()) or 1.0)
    regs = tuple(names.values())

    def design(rows, variables):
        return [(_features(r, variables, scales), z) for _, r, z in rows]

    def explain(variables):
        d_est, d_val = design(est, variables), design(val, variables)
        res = {}
        for out in outputs:
            X = np.vstack([X for X, z in d_est if out in z])
            y = np.concatenate([z[out] for _, z in d_est if out in z])
            A = X.T @ X
            A += RIDGE * np.trace(A) / A.shape[0] * np.eye(A.shape[0])
            coef = np.linalg.solve(A, X.T @ y)
            Xv = [X for X, z in d_val if out in z]
            yv = np.concatenate([z[out] for _, z in d_val if out in z])
            pred = np.concatenate([X @ coef for X in Xv])
            ms0 = float(np.mean(yv ** 2))
            ms1 = float(np.mean((yv - pred) ** 2))
            res[out] = (ms0, ms1)
        return res

    full = explain(regs)
    out = {'model': f'NFIR polynomial, degree ≤ 3 in {", ".join(names)}, lags {list(LAGS)} '
                    'samples; fitted on the estimation residual, scored held out',
           'outputs': {}}
    for o, (ms0, ms1) in full.items():
        share = max(0.0, 1.0 - ms1 / ms0) if ms0 > 0 else 0.0
        excess = ms0 - 1.0
        out['outputs'][o] = {
            'held_out_share': share,
            'share_of_excess_over_floor': (max(0.0, (ms0 - ms1) / excess) if excess > 0
                                           else 0.0),
            'residual_over_floor_before': float(np.sqrt(ms0)),
            'residual_over_floor_after': float(np.sqrt(ms1))}
    # which variable matters: the held-out gain lost without its columns
    loss = {}
    for v, name in names.items():
        rest = tuple(n for n in regs if n != name)
        if not rest:
            loss[v] = sum(full[o][0] - full[o][1] for o in full)
            continue
        part = explain(rest)
        loss[v] = sum((full[o][0] - full[o][1]) - (part[o][0] - part[o][1]) for o in full)
    out['variable_importance'] = loss
    dominant = max(loss, key=lambda v: loss[v]) if loss else None
    out['dominant_variable'] = dominant
    return out


def experiment(closest: str | None, signature: str, dominant: str | None) -> str:
    """What would tell the unexplained effect from the closest library mechanism."""
    what = EXPERIMENT.get(dominant or 'memory', EXPERIMENT['memory'])
    if closest is None:
        return f'no library mechanism came close; to characterise the effect: {what}'
    return (f'{closest} acts in "{signature}"; the unexplained part depends most on the '
            f'{dominant or "history"}: {what} would show whether it follows {closest} '
            f'or not')
