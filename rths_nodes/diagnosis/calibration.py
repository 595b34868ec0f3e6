"""Parameters before physics: which nominal parameters the recordings determine, and how far
the re-estimated ones moved.

Every nominal parameter the model gives (not null) is a candidate; those the model file lists
under `calibrate` are always re-estimated.  The others are re-estimated when the estimation
data determine them: from the Jacobian J of the normalised residual with respect to the
relative parameter change x_i = p_i/|p_i,0| at the nominal, the covariance

    C = s²·A⁻¹(Jᵀ diag(τ) J)A⁻¹,   A = JᵀJ,   s² = 1

(noise at the floor has unit variance in these units; τ, each row's series τ_int, counts
correlated samples once: a fixed carriage's quantised θ, τ_int ~ 10³, determines little) gives
the relative standard error RSE_i = √C_ii the parameter would have if the model fitted to the
floor.  (The standard errors reported after the fit use s² = max(1, RSS/(n − p)) at the fitted
point instead; at the nominal, before re-estimation, the RSS is the very misfit that the
re-estimation removes.)  Parameters are dropped one at a time, the worst
first, until the rest are determined: a direction of JᵀJ with eigenvalue below
COLLINEAR·λ_max drops the parameter that dominates it, else the parameter with the largest RSE
if it exceeds RSE_MAX; reference quantities (a gain, a pulley radius) go first either way.

A re-estimated parameter is bounded to [p_0/RANGE, p_0·RANGE] within its physical bounds (for
a signed one ±RANGE·|p_0| about p_0); one the fit pushes to an edge of that range is held at
the model file's value instead and reported (`range_edges`: it stands in for missing
physics).  After the fit, a parameter whose change exceeds MOVED_SIGMAS standard errors is a
`parameter_change` finding ("b 20.0 → 18.3 ± 0.4"), never a mechanism; a library mechanism
that is the same term as a re-estimated nominal parameter (viscous friction and b) is not
tried, since the parameter already is it.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from rths_nodes.diagnosis.mechanisms import ParameterSpec
from rths_nodes.small_linalg import gram_inverse

logger = logging.getLogger(__name__)

RSE_MAX = 0.1          # relative standard error above which a parameter is not re-estimated
DIVERGED = 1e100      # a Jacobian entry beyond this: the perturbed model diverged
COLLINEAR = 1e-8       # eigenvalue ratio of the scaled JᵀJ below which a direction is lost
RANGE = 10.0           # re-estimated within p_0/RANGE … p_0·RANGE
MOVED_SIGMAS = 3.0     # a change larger than this many standard errors is reported
DROP_FIRST = ('gain', 'pulley_radius', 'output_gain')   # reference quantities: dropped first

# library mechanisms that are the same term as a nominal parameter, per family
NOMINAL_EQUIVALENT = {
    'actuator': {'viscous_friction': 'viscous_damping', 'coulomb_friction': 'coulomb_friction'},
    'mechanical_1dof': {'viscous_friction': 'viscous', 'coulomb_friction': 'coulomb',
                        'offset': 'offset'},
}

NOMINAL_UNITS = {
    'actuator': {'inertia': 'kg m^2', 'viscous_damping': 'N m s/rad', 'coulomb_friction': 'N m',
                 'cable_stiffness': 'N/m', 'motor_stiffness': 'N/rad', 'pulley_radius': 'm'},
    'mechanical_1dof': {'mass': 'kg', 'gain': 'N/unit of u', 'stiffness': 'N/unit',
                        'viscous': 'N s/unit', 'coulomb': 'N', 'offset': 'N'},
}


@dataclass
class Identifiability:
    """The parameters to re-estimate and, for every candidate, its RSE and why it was kept or
    skipped."""

    chosen: list
    table: dict


def candidates(family) -> list[str]:
    """Nominal parameters that may be re-estimated: every one the model gives, except a
    reference that defines the scale of the compared output (the gain of an inverse-dynamics
    model, whose measured force is built with it)."""
    skip = set()
    if getattr(family, 'evaluation', '') == 'inverse_dynamics':
        skip.add('gain')
    return [n for n, v in family.nominal.items()
            if v is not None and np.isfinite(v) and n not in skip]


def equivalent_mechanisms(family, calibrated: list[str]) -> dict[str, str]:
    """{mechanism: nominal parameter} for the library terms the re-estimated nominal already
    is (so they are not tried as missing physics)."""
    table = NOMINAL_EQUIVALENT.get(family.name, {})
    return {m: p for m, p in table.items() if p in calibrated}


def specs(family, names: list[str]) -> list[ParameterSpec]:
    """Bounds of the re-estimated nominal parameters: the family's physical bounds, narrowed to
    RANGE about the nominal."""
    saved = family.calibrate
    family.calibrate = list(names)
    try:
        base = {s.name: s for s in family.calibration_specs()}
    finally:
        family.calibrate = saved
    out = []
    for n in names:
        s = base[n]
        p0 = float(family.nominal[n])
        if p0 > 0 and s.lower >= 0:
            lo, hi = max(s.lower, p0 / RANGE), min(s.upper, p0 * RANGE)
        else:
            lo, hi = max(s.lower, p0 - RANGE * abs(p0)), min(s.upper, p0 + RANGE * abs(p0))
        if not hi > lo:
            lo, hi = s.lower, s.upper
        out.append(ParameterSpec(n, s.unit, lo, hi, max(abs(p0), s.scale)))
    return out


def range_edges(family, specs_: list[ParameterSpec], nominal: dict) -> list[str]:
    """Re-estimated parameters in `nominal` that sit at an edge of the RANGE about the model
    file's value (not at a physical bound, e.g. a friction at zero): a value RANGE times off
    is no parameter error; the fit pushed it there to stand in for something else (a delay
    taken for ten times the inertia)."""
    out = []
    for s in specs_:
        p0 = float(family.nominal[s.name])
        edges = ((p0 / RANGE, p0 * RANGE) if p0 > 0 and s.lower >= 0 else
                 (p0 - RANGE * abs(p0), p0 + RANGE * abs(p0)))
        binding = [e for e in edges
                   if np.isclose(e, s.lower, rtol=1e-9) or np.isclose(e, s.upper, rtol=1e-9)]
        if any(np.isclose(nominal[s.name], e, rtol=1e-6) for e in binding):
            out.append(s.name)
    return out


def jacobian(residual, x0: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward-difference Jacobian of residual(x) at x0 with the given steps; and r(x0)."""
    r0 = residual(x0)
    J = np.empty((r0.size, x0.size))
    for i in range(x0.size):
        x = x0.copy()
        x[i] += steps[i]
        J[:, i] = (residual(x) - r0) / steps[i]
    return J, r0


def covariance(J: np.ndarray, r: np.ndarray | None, tau: float | np.ndarray) -> np.ndarray:
    """Covariance of the least-squares estimate in the units of the columns of J, for
    residuals r normalised by the floor (s² = 1, the floor, when r is None).

    `tau` one τ̄ for all rows: s²·τ̄·(JᵀJ)⁻¹, s² = max(1, rᵀr/(n − p)).  `tau` per row (each
    row's series τ_int): the sandwich s²·A⁻¹(Jᵀ diag(τ) J)A⁻¹, A = JᵀJ, s² = max(1,
    Σ r²/τ / (n_eff − p)), n_eff = Σ 1/τ: a series whose noise is correlated over τ samples
    informs a parameter τ times less than as many independent samples, however many rows it
    has (one τ̄ for all would let the most correlated series set the errors).
    Pseudo-inverses where singular, of JᵀJ with J's columns scaled (`gram_inverse`)."""
    n, p = J.shape
    if np.ndim(tau) == 0:
        s2 = 1.0 if r is None else max(1.0, float(r @ r) / max(n - p, 1))
        return s2 * float(tau) * gram_inverse(J)
    tau = np.asarray(tau, dtype=float)
    s2 = 1.0 if r is None else max(1.0, float(np.sum(r ** 2 / tau)) /
                                   max(float(np.sum(1.0 / tau)) - p, 1.0))
    inv = gram_inverse(J)
    return s2 * inv @ (J.T @ (tau[:, None] * J)) @ inv


def select(J: np.ndarray, r: np.ndarray, names: list[str], tau: float | np.ndarray,
           forced: list[str]) -> Identifiability:
    """Drop the parameters the data do not determine (see the module text).  J's columns are
    the derivatives with respect to the relative changes of `names`; `tau` the rows' τ_int
    (one for all, or one per row: covariance)."""
    with np.errstate(invalid='ignore'):     # a diverged column: inf or beyond JᵀJ's range
        finite = np.all(np.isfinite(J), axis=0) & (np.max(np.abs(J), axis=0) < DIVERGED)
    active = [i for i, n in enumerate(names)
              if finite[i] and (np.any(J[:, i]) or n in forced)]
    table = {n: {'identifiable': False, 'relative_standard_error': float('inf'),
                 'why': ('the recordings do not depend on it' if finite[i] else
                         'the model gives no finite output when it moves')}
             for i, n in enumerate(names) if i not in active}
    while active:
        free = [i for i in active if names[i] not in forced]
        A = J[:, active].T @ J[:, active]
        d = 1.0 / np.sqrt(np.maximum(np.diag(A), 1e-300))
        w, V = np.linalg.eigh(A * d[:, None] * d[None, :])
        # how well the data determine each parameter if the model fits to the floor: the
        # residual at the nominal, before re-estimation, would count the very misfit the
        # re-estimation removes (a moved τ_c looked unidentifiable and came back as a
        # coulomb_friction "mechanism")
        C = covariance(J[:, active], None, tau)
        rse = np.sqrt(np.maximum(np.diag(C), 0.0))
        drop, why = None, ''
        if w[0] < COLLINEAR * w[-1] and free:
            weight = {i: abs(V[active.index(i), 0]) for i in free}
            ref = [i for i in free if names[i] in DROP_FIRST and weight[i] > 0.1]
            drop = max(ref or free, key=lambda i: weight[i])
            partners = [names[i] for i in active
                        if i != drop and abs(V[active.index(i), 0]) > 0.1]
            why = f'collinear with {", ".join(partners) or "the others"} on these recordings'
        else:
            poor = [i for i in free if rse[active.index(i)] > RSE_MAX]
            ref = [i for i in poor if names[i] in DROP_FIRST]
            worst = max(ref or poor, key=lambda i: rse[active.index(i)], default=None)
            if worst is not None:
                drop = worst
                why = (f'relative standard error {100 * rse[active.index(worst)]:.3g} % > '
                       f'{100 * RSE_MAX:g} %')
        if drop is None:
            for k, i in enumerate(active):
                table[names[i]] = {
                    'identifiable': True, 'relative_standard_error': float(rse[k]),
                    'why': ('listed under calibrate' if names[i] in forced else
                            f'relative standard error {100 * rse[k]:.3g} % ≤ '
                            f'{100 * RSE_MAX:g} %')}
            break
        table[names[drop]] = {'identifiable': False,
                              'relative_standard_error': float(rse[active.index(drop)]),
                              'why': why}
        active.remove(drop)
    chosen = [n for n in names if table.get(n, {}).get('identifiable')]
    return Identifiability(chosen, table)


def changes(nominal0: dict, nominal: dict, se: dict, family_name: str,
            specs_: list[ParameterSpec]) -> tuple[list[dict], list[dict]]:
    """The `parameter_change` findings (change > MOVED_SIGMAS·SE) and the re-estimated
    parameters that did not move."""
    moved, kept = [], []
    units = NOMINAL_UNITS.get(family_name, {})
    bounds = {s.name: (s.lower, s.upper) for s in specs_}
    for name in se:
        a, b, e = float(nominal0[name]), float(nominal[name]), float(se[name])
        lo, hi = bounds.get(name, (-np.inf, np.inf))
        at_bound = bool(np.isclose(b, lo, rtol=1e-6) or np.isclose(b, hi, rtol=1e-6))
        entry = {'kind': 'parameter_change', 'parameter': name, 'nominal': a, 'estimate': b,
                 'standard_error': e, 'unit': units.get(name, ''),
                 'relative_change': (b - a) / a if a else float('inf'),
                 'at_bound': at_bound,
                 'text': f'{name} {a:.4g} → {b:.4g} ± {e:.2g}' +
                         (' (at its bound)' if at_bound else '')}
        (moved if abs(b - a) > MOVED_SIGMAS * e or at_bound else kept).append(entry)
    return moved, kept
