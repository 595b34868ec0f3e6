"""Physics beyond Eq. 3 that a diagnosis can add to the actuator model (`rths diagnose`),
shared by the diagnosis tool and the `actuator` node so both simulate the same plant.

Each mechanism has named parameters, as written in a model YAML under
`actuator.ros__parameters.mechanisms`::

    coulomb_friction    delta_tau_c [N m]     added to the friction level (total >= 0)
    stribeck_friction   tau_s [N m], v_s [rad/s]: level += tau_s·exp(−(θ̇/v_s)²)
    quadratic_friction  coefficient [N m s²/rad²]: level += c_q·θ̇²
    viscous_friction    delta_b [N m s/rad]   added to b (exact in the ZOH)
    cable_damping       coefficient [N s/m]   f_line += c·ė, e = z + r·θ
    cable_viscoelastic  k2 [N/m], tau_v [s]   Maxwell arm k2·(e − e_v), ė_v = (e − e_v)/τ_v
    slack               length [m]            tension-only line, no force while e <= δ
    stiffness_hardening k3 [N/m³]             f_line += k3·e³
    time_delay          delay [s]             τ_in(t − d)
    input_saturation    tau_max [N m]         τ_in clipped at ±τ_max
    offset              f0 [N]                load-cell zero: f_out += f0

The kernel vector m holds them in SLOT order; with every mechanism absent the augmented
substep is exactly Eq. 3's substep (rths_nodes.motor_model).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .motor_model import substep, zoh_matrices

PARAMS = {
    'coulomb_friction': ('delta_tau_c',),
    'stribeck_friction': ('tau_s', 'v_s'),
    'viscous_friction': ('delta_b',),
    'quadratic_friction': ('coefficient',),
    'cable_damping': ('coefficient',),
    'cable_viscoelastic': ('k2', 'tau_v'),
    'slack': ('length',),
    'stiffness_hardening': ('k3',),
    'time_delay': ('delay',),
    'input_saturation': ('tau_max',),
    'offset': ('f0',),
}
SLOT = {('coulomb_friction', 'delta_tau_c'): 0, ('stribeck_friction', 'tau_s'): 1,
        ('stribeck_friction', 'v_s'): 2, ('viscous_friction', 'delta_b'): 3,
        ('quadratic_friction', 'coefficient'): 4, ('cable_damping', 'coefficient'): 5,
        ('cable_viscoelastic', 'k2'): 6, ('cable_viscoelastic', 'tau_v'): 7,
        ('slack', 'length'): 8, ('stiffness_hardening', 'k3'): 9,
        ('time_delay', 'delay'): 10, ('input_saturation', 'tau_max'): 11,
        ('offset', 'f0'): 12}
N_SLOTS = 14            # slot 13: slack switched on
POSITIVE = {('stribeck_friction', 'v_s'), ('cable_viscoelastic', 'tau_v'),
            ('input_saturation', 'tau_max')}
SIGNED = {('offset', 'f0'), ('coulomb_friction', 'delta_tau_c'),
          ('viscous_friction', 'delta_b')}


def mechanism_vector(mechanisms: dict[str, dict]) -> np.ndarray:
    """Kernel vector of mechanism parameters (absent terms have no effect)."""
    m = np.zeros(N_SLOTS)
    m[2] = 1.0          # v_s (irrelevant while τ_s = 0)
    m[7] = 1.0          # τ_v (irrelevant while k2 = 0)
    m[11] = np.inf      # τ_max
    for mech, values in mechanisms.items():
        if mech not in PARAMS:
            raise ValueError(f'unknown mechanism {mech!r}; known: {", ".join(PARAMS)}')
        for key, value in values.items():
            if (mech, key) not in SLOT:
                raise ValueError(f'mechanism {mech!r} has no parameter {key!r} '
                                 f'(expected {", ".join(PARAMS[mech])})')
            value = float(value)
            if not np.isfinite(value) or ((mech, key) in POSITIVE and value <= 0.0) or (
                    (mech, key) not in POSITIVE | SIGNED and value < 0.0):
                raise ValueError(f'mechanism {mech}.{key} = {value} is not physical')
            m[SLOT[(mech, key)]] = value
        if mech == 'slack':
            m[13] = 1.0
    return m


@njit(cache=True)
def plant_tables(p: np.ndarray, m: np.ndarray, h: float):
    """Parameter vectors and ZOH matrices of the taut and the slack line for substep h [s],
    and the Maxwell arm's relaxation factor over h."""
    r = p[5]
    p_taut = p.copy()
    p_taut[1] = p[1] + m[3] + r * r * m[5]
    p_slack = p.copy()
    p_slack[1] = p[1] + m[3]
    p_slack[3] = 0.0
    return (p_taut, zoh_matrices(p_taut, h), p_slack, zoh_matrices(p_slack, h),
            np.exp(-h / m[7]))


@njit(cache=True)
def line_force(theta, theta_dot, e_v, z, z_dot, p, m):
    """True line force [N] (without the load cell's offset) for the augmented model."""
    r, k = p[5], p[3]
    e = z + r * theta - m[8]
    if m[13] > 0.5 and e <= 0.0:
        return 0.0
    return k * e + m[5] * (z_dot + r * theta_dot) + m[6] * (e - e_v) + m[9] * e * e * e


@njit(cache=True)
def augmented_substep(theta, theta_dot, e_v, tau, z, z_dot, p, m, p_taut, pg_taut,
                      p_slack, pg_slack, relax):
    """One substep of Eq. 3 with the mechanisms m; τ [N m] already delayed and saturated.
    Returns θ, θ̇ and the Maxwell arm state e_v [m]."""
    r = p[5]
    delta = m[8]
    e = z + r * theta - delta
    level = p[2] + m[0] + m[4] * theta_dot * theta_dot
    if m[1] > 0.0:
        level += m[1] * np.exp(-(theta_dot / m[2]) ** 2)
    if level < 0.0:
        level = 0.0
    if m[13] < 0.5 or e > 0.0:
        ext = r * m[6] * (e - e_v) + r * m[9] * e * e * e + r * m[5] * z_dot
        q = p_taut.copy()
        q[2] = level
        theta, theta_dot = substep(theta, theta_dot, tau - ext, z - delta, q, pg_taut)
    else:
        q = p_slack.copy()
        q[2] = level
        theta, theta_dot = substep(theta, theta_dot, tau, 0.0, q, pg_slack)
    e_new = z + r * theta - delta
    return theta, theta_dot, e_new + (e_v - e_new) * relax


@njit(cache=True)
def simulate(tau_in, z, z_dot, dt, substeps, p, m, theta0, theta_dot0=0.0):
    """Eq. 3 with the mechanisms m over a sampled record: τ_in [N m] (delayed and
    saturated here), z [m] and ż [m/s] held over each interval of dt [s], `substeps`
    substeps each.  Returns θ [rad], θ̇ [rad/s], f_out [N] (with the load-cell offset) and
    the line stretch z + r·θ [m] at the sample instants."""
    n = tau_in.shape[0]
    p_taut, pg_taut, p_slack, pg_slack, relax = plant_tables(p, m, dt / substeps)
    r = p[5]
    theta, theta_dot = np.empty(n), np.empty(n)
    f_out, stretch = np.empty(n), np.empty(n)
    th, w = theta0, theta_dot0
    e_v = z[0] + r * theta0 - m[8]
    lag = m[10] / dt
    for i in range(n):
        j = i - lag
        if j <= 0.0:
            tau = tau_in[0]
        else:
            j0 = int(j)
            frac = j - j0
            tau = tau_in[j0] if j0 + 1 >= n else (1.0 - frac) * tau_in[j0] + frac * tau_in[j0 + 1]
        tau = saturate(tau, m)
        theta[i], theta_dot[i] = th, w
        f_out[i] = line_force(th, w, e_v, z[i], z_dot[i], p, m) + m[12]
        stretch[i] = z[i] + r * th
        for _ in range(substeps):
            th, w, e_v = augmented_substep(th, w, e_v, tau, z[i], z_dot[i], p, m, p_taut,
                                           pg_taut, p_slack, pg_slack, relax)
    return theta, theta_dot, f_out, stretch


@njit(cache=True)
def saturate(tau, m):
    """Input saturation at ±τ_max (no effect while τ_max = inf)."""
    if tau > m[11]:
        return m[11]
    if tau < -m[11]:
        return -m[11]
    return tau
