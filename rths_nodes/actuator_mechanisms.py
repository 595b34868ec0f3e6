"""Physics beyond Eq. 3 that a diagnosis can add to the actuator model (`rths diagnose`),
shared by the diagnosis tool and the `actuator` node so both simulate the same plant.

Each mechanism has named parameters, as written in a model YAML under
`actuator.ros__parameters.mechanisms`::

    coulomb_friction    delta_tau_c [N m]     added to the friction level (total >= 0)
    stribeck_friction   tau_s [N m], v_s [rad/s]: level += tau_s·exp(−(θ̇/v_s)²)
    presliding_friction stiffness σ0 [N m/rad], damping σ1 [N m s/rad]: LuGre bristle in
                        place of level·sgn θ̇ (Dahl with σ1 = 0), see `bristle_relax`
    regularised_friction speed ω_r [rad/s]: level·tanh(θ̇/ω_r) in place of level·sgn θ̇
    quadratic_friction  coefficient [N m s²/rad²]: level += c_q·θ̇²
    viscous_friction    delta_b [N m s/rad]   added to b (exact in the ZOH)
    cable_damping       coefficient [N s/m]   f_line += c·ė, e = z + r·θ
    cable_viscoelastic  k2 [N/m], tau_v [s]   Maxwell arm k2·(e − e_v), ė_v = (e − e_v)/τ_v
    slack               length [m]            tension-only line, no force while e <= δ
                                              or while its damping would make it push
    stiffness_hardening k3 [N/m³]             f_line += k3·e³
    time_delay          delay [s]             τ_in(t − d)
    input_saturation    tau_max [N m]         τ_in clipped at ±τ_max
    offset              f0 [N]                load-cell zero: f_out += f0

The kernel vector m holds them in SLOT order; with every mechanism absent the augmented
substep is exactly Eq. 3's substep (rths_nodes.motor_model).  Two slots are kernel state, not
parameters: BRISTLE, the bristle deflection z [rad] of presliding friction carried from one
substep to the next (the actuator node keeps its m for the whole run, so its bristle persists
across control steps; `simulate` works on a copy), SUBSTEP, the substep length h [s] that
`plant_tables` records for the bristle's midpoint, and TAU_OVER_H, τ_v/h for the Maxwell
arm's relaxation (recorded there too, not divided out at every substep).

The smooth laws (presliding, regularised) are held over a substep as a torque on top of the
exact ZOH of the linear part, so the substep must resolve their poles: `substeps_from_rate`.

Speed: the set-valued path's per-substep functions are inlined (numba inline='always'), take the
taut or slack line as a row of one plant table rather than as arrays picked in a branch, and
compile with error_model='numpy' (a division by zero gives inf, not an exception: the
parameters are checked in `mechanism_vector`).  That made a diagnosis prediction 2.2-2.4x
faster with bit-identical results; `scripts/bench_kernel.py` prints the cost per substep.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .motor_model import substep_of, zoh_matrices

PARAMS = {
    'coulomb_friction': ('delta_tau_c',),
    'stribeck_friction': ('tau_s', 'v_s'),
    'presliding_friction': ('stiffness', 'damping'),
    'regularised_friction': ('speed',),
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
        ('offset', 'f0'): 12, ('presliding_friction', 'stiffness'): 14,
        ('presliding_friction', 'damping'): 15, ('regularised_friction', 'speed'): 16}
SLACK_ON, BRISTLE, SUBSTEP, TAU_OVER_H = 13, 17, 18, 19   # slack on; kernel state (above)
TAUT, SLACK = 0, 1      # rows of the plant table (`plant_tables`)
N_SLOTS = 20
POSITIVE = {('stribeck_friction', 'v_s'), ('cable_viscoelastic', 'tau_v'),
            ('input_saturation', 'tau_max'), ('presliding_friction', 'stiffness'),
            ('regularised_friction', 'speed')}
KAPPA = 0.2             # largest |pole|·h of a substep with an explicitly held force [rad]
# largest |pole|·h of the taut line while a moving carriage's z and ż are held at each
# substep's midpoint: measured on the strong cable damping (c = 20 kN s/m, pole 6964 1/s),
# the load cell then departs from a converged simulation by 0.048 of its noise RMS at 14
# substeps (0.57 at the 4 substeps of the set-valued law, |pole|·h = 1.7)
CARRIAGE_KAPPA = 0.5
# largest Stribeck slope·h (`stribeck_rate`).  Measured on the strong Stribeck step (τ_s 0.5
# N m, v_s 5 mrad/s, fixed carriage): at KAPPA (11 substeps) θ departs from a converged
# simulation by 0.35 of the encoder's noise, and on the own generator (22 substeps) a fit
# buys that back with a quadratic friction term the plant does not have; at 0.1 (22
# substeps) by 0.07, and it does not
STRIBECK_KAPPA = 0.1
MAX_SUBSTEPS = 64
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
            m[SLACK_ON] = 1.0
    return m


def substeps_from_rate(rate: float, dt: float, floor: int, kappa: float = KAPPA) -> int:
    """Substeps per sample interval dt [s] so that rate·h ≤ kappa for the fastest rate
    [1/s] a held force must follow; at least `floor`, at most MAX_SUBSTEPS."""
    n = int(np.ceil(dt * rate / kappa)) if np.isfinite(rate) else MAX_SUBSTEPS
    return int(min(max(n, floor, 1), MAX_SUBSTEPS))


def taut_line_rate(p: np.ndarray, m: np.ndarray) -> float:
    """Fastest pole [1/s] of the taut line's linear part, I·s² + (b + Δb + r²c)·s + K_θ:
    with the carriage held at each substep's midpoint, the substep must resolve it
    (CARRIAGE_KAPPA)."""
    r = p[5]
    poles = np.roots([p[0], p[1] + m[3] + r * r * m[5], r * r * p[3] + r * p[4]])
    return float(np.max(np.abs(poles)))


def smooth_friction_rate(p: np.ndarray, m: np.ndarray, speed: float = 0.0) -> float:
    """Fastest rate [1/s] of a smooth friction law on Eq. 3's drum: the bristle poles of
    I·s² + (b + σ1)·s + (K_θ + σ0) and its relaxation rate σ0·|θ̇|/τ_c at the largest speed
    [rad/s] expected, or the tanh slope τ_c/(ω_r·I); 0 without them."""
    inertia, b, r = p[0], p[1] + m[3], p[5]
    k = r * r * p[3] + r * p[4]
    level = max(p[2] + m[0] + m[1], 0.0)
    if m[14] > 0.0 and level > 0.0:
        poles = float(np.max(np.abs(np.roots([inertia, b + m[15], k + m[14]]))))
        return max(poles, m[14] * abs(speed) / level)
    if m[16] > 0.0 and level > 0.0:
        return level / (m[16] * inertia)
    return 0.0


def stribeck_rate(p: np.ndarray, m: np.ndarray) -> float:
    """The Stribeck drop's steepest slope on the drum, τ_s·√2·e^(−1/2)/(v_s·I) [1/s] (at
    |θ̇| = v_s/√2): the level held over a substep must follow it (STRIBECK_KAPPA), or the
    break-away is smeared; 0 without it."""
    return m[1] * np.sqrt(2.0) * np.exp(-0.5) / (m[2] * p[0]) if m[1] > 0.0 else 0.0


@njit(cache=True, inline='always', error_model='numpy')
def bristle_relax(z, travel, level, sigma0):
    """Bristle deflection of LuGre friction after a displacement `travel` at constant speed:
    the exact solution of dz/dq = sgn q̇ − σ0·z/g, z·e^−a + travel·(1 − e^−a)/a with
    a = σ0·|travel|/g (g the friction level, σ0 the bristle stiffness; any consistent
    units, e.g. [rad], [N m], [N m/rad])."""
    a = sigma0 * abs(travel) / level
    if a < 1e-12:
        return z + travel
    return z * np.exp(-a) - travel * np.expm1(-a) / a


@njit(cache=True, inline='always', error_model='numpy')
def held_friction(speed, level, z, h, sigma0, sigma1, speed_reg):
    """Friction force held over a substep h [s] by a smooth law: the LuGre bristle force
    σ0·z + σ1·ż at the substep's midpoint (predicted with the speed held; the midpoint
    keeps the bristle spring from being energised by the splitting), else level·tanh."""
    if level <= 0.0:
        return 0.0
    if sigma0 > 0.0:
        zm = bristle_relax(z, speed * 0.5 * h, level, sigma0)
        return sigma0 * zm + sigma1 * (speed - sigma0 * abs(speed) / level * zm)
    return level * np.tanh(speed / speed_reg)


@njit(cache=True)
def plant_tables(p: np.ndarray, m: np.ndarray, h: float):
    """The plant table for substep h [s]: row TAUT for the taut line, row SLACK for the slack
    one, each [k_cable, k_motor, r, Φ00, Φ01, Γ0, Φ10, Φ11, Γ1] (`motor_model.substep_of`),
    and the Maxwell arm's relaxation factor over h.  Records h in m[SUBSTEP] and τ_v/h in
    m[TAU_OVER_H]."""
    m[SUBSTEP] = h
    m[TAU_OVER_H] = m[7] / h
    r = p[5]
    table = np.empty((2, 9))
    for row in (TAUT, SLACK):
        q = p.copy()
        if row == TAUT:
            q[1] = p[1] + m[3] + r * r * m[5]
        else:
            q[1] = p[1] + m[3]
            q[3] = 0.0
        g = zoh_matrices(q, h)
        table[row, 0], table[row, 1], table[row, 2] = q[3], q[4], q[5]
        table[row, 3:6] = g[0]
        table[row, 6:9] = g[1]
    return table, np.exp(-h / m[7])


@njit(cache=True, inline='always', error_model='numpy')
def _linear_substep(theta, theta_dot, drive, z_line, table, row, level):
    """Eq. 3's exact substep on row `row` of the plant table, friction level [N m]."""
    t = table
    return substep_of(theta, theta_dot, drive, z_line, t[row, 0], t[row, 1], t[row, 2],
                      t[row, 3], t[row, 4], t[row, 5], t[row, 6], t[row, 7], t[row, 8], level)


@njit(cache=True, inline='always', error_model='numpy')
def line_force(theta, theta_dot, e_v, z, z_dot, p, m):
    """True line force [N] (without the load cell's offset) for the augmented model."""
    r = p[5]
    e = z + r * theta - m[8]
    f = taut_force(e, e_v, z_dot + r * theta_dot, p, m)
    if m[SLACK_ON] > 0.5 and (e <= 0.0 or f < 0.0):
        return 0.0
    return f


@njit(cache=True, inline='always', error_model='numpy')
def taut_force(e, e_v, e_dot, p, m):
    """Force [N] of the line at stretch e [m] and stretch rate ė [m/s] while taut: the
    cable's spring and damping, the Maxwell arm and the hardening."""
    return p[3] * e + m[5] * e_dot + m[6] * (e - e_v) + m[9] * e * e * e


@njit(cache=True, inline='always', error_model='numpy')
def is_taut(e, e_v, e_dot, p, m):
    """Whether the line pulls: always without slack; with it (a tension-only line), while
    stretched and pulling, e > 0 and f_line > 0 (a damped line that unloads faster than its
    spring can follow goes slack before its stretch reaches zero: it cannot push)."""
    return m[SLACK_ON] < 0.5 or (e > 0.0 and taut_force(e, e_v, e_dot, p, m) > 0.0)


@njit(cache=True, inline='always', error_model='numpy')
def augmented_substep(theta, theta_dot, e_v, tau, z, z_dot, p, m, table, relax):
    """One substep of Eq. 3 with the mechanisms m; τ [N m] already delayed and saturated;
    z [m] and ż [m/s] the carriage's at the substep's midpoint; `table` and `relax` from
    `plant_tables`.  Returns θ, θ̇ and the Maxwell arm state e_v [m].

    Second order in the substep for the terms held explicitly: the line stretch that the
    Maxwell arm, the hardening and the slack test see is taken at the substep's midpoint
    (θ + θ̇·h/2 with z there; θ at the start with z at the midpoint would be off by ż·h/2),
    a speed-dependent level (Stribeck, quadratic) at the midpoint speed of a predictor
    substep, and the Maxwell arm relaxes towards a stretch moving linearly over the
    substep.  `scripts/bench_kernel.py --convergence` prints the orders measured."""
    r = p[5]
    delta = m[8]
    e0 = z + r * theta - delta
    e = e0 + 0.5 * r * theta_dot * m[SUBSTEP]
    level = friction_level(theta_dot, p, m)
    if m[14] > 0.0 or m[16] > 0.0:
        return _smooth_substep(theta, theta_dot, e_v, tau, z, z_dot, p, m, table, relax, level)
    if is_taut(e, e_v, z_dot + r * theta_dot, p, m):
        ext = r * m[6] * (e - e_v) + r * m[9] * e * e * e + r * m[5] * z_dot
        drive, z_line, row = tau - ext, z - delta, TAUT
    else:
        drive, z_line, row = tau, 0.0, SLACK
    if m[1] > 0.0 or m[4] > 0.0:
        _, predicted = _linear_substep(theta, theta_dot, drive, z_line, table, row, level)
        level = friction_level(0.5 * (theta_dot + predicted), p, m)
    theta, theta_dot = _linear_substep(theta, theta_dot, drive, z_line, table, row, level)
    return theta, theta_dot, maxwell_relax(e_v, e0, z + r * theta - delta, relax,
                                           m[TAU_OVER_H])


@njit(cache=True, inline='always', error_model='numpy')
def maxwell_relax(e_v, e_start, e_end, relax, tau_over_h):
    """The Maxwell arm's state e_v [m] after a substep h over which the stretch moves
    linearly from e_start to e_end [m]: exact for ė_v = (e − e_v)/τ_v, with
    relax = exp(−h/τ_v) and tau_over_h = τ_v/h."""
    return e_end + (e_v - e_start) * relax - (e_end - e_start) * (1.0 - relax) * tau_over_h


@njit(cache=True, error_model='numpy')
def _smooth_substep(theta, theta_dot, e_v, tau, z, z_dot, p, m, table, relax, level):
    """`augmented_substep` with a smooth friction law: the friction torque is held over the
    substep (`held_friction`, at the midpoint of a predictor substep) and the ZOH propagates
    the linear part without the set-valued term (level 0); the bristle then follows the
    substep's displacement exactly (`bristle_relax`)."""
    r = p[5]
    delta = m[8]
    h = m[SUBSTEP]
    e0 = z + r * theta - delta
    e = e0 + 0.5 * r * theta_dot * h
    taut = is_taut(e, e_v, z_dot + r * theta_dot, p, m)
    row = TAUT if taut else SLACK
    drive = tau
    if taut:
        drive = tau - (r * m[6] * (e - e_v) + r * m[9] * e * e * e + r * m[5] * z_dot)
    z_line = z - delta if taut else 0.0
    fric = held_friction(theta_dot, level, m[BRISTLE], h, m[14], m[15], m[16])
    predicted, _ = _linear_substep(theta, theta_dot, drive - fric, z_line, table, row, 0.0)
    speed = (predicted - theta) / h
    level = friction_level(speed, p, m)
    fric = held_friction(speed, level, m[BRISTLE], h, m[14], m[15], m[16])
    start = theta
    theta, theta_dot = _linear_substep(theta, theta_dot, drive - fric, z_line, table, row, 0.0)
    if m[14] > 0.0:
        m[BRISTLE] = bristle_relax(m[BRISTLE], theta - start, level, m[14]) if level > 0.0 \
            else 0.0
    return theta, theta_dot, maxwell_relax(e_v, e0, z + r * theta - delta, relax,
                                           m[TAU_OVER_H])


@njit(cache=True, inline='always', error_model='numpy')
def friction_level(theta_dot, p, m):
    """Friction level [N m] ≥ 0 at speed θ̇: τ_c + Δτ_c + c_q·θ̇² + Stribeck."""
    level = p[2] + m[0] + m[4] * theta_dot * theta_dot
    if m[1] > 0.0:
        level += m[1] * np.exp(-(theta_dot / m[2]) ** 2)
    return max(level, 0.0)


# nogil: the diagnosis simulates its datasets in threads
@njit(cache=True, nogil=True, error_model='numpy')
def simulate(tau_in, z, z_dot, dt, substeps, p, m, theta0, theta_dot0=0.0,
             carriage_moves=False, arm0=0.0, lead=0):
    """Eq. 3 with the mechanisms m over a sampled record: τ_in [N m] (delayed and
    saturated here) held over each interval of dt [s], `substeps` substeps each; τ_in may
    begin with `lead` samples from before the record's first (the input a delay reaches
    back to: without them the first sample's value is held there); z [m] and
    ż [m/s] held over the interval too (as the rig's actuator holds them), or, with
    `carriage_moves`, moving on within it as a bench carriage does: each substep holds them
    interpolated to its midpoint (holding z over a sample lags the line by dt/2, k·ż·dt/2 of
    force).  The Maxwell arm starts stretched by arm0 [m] (e − e_v; 0: relaxed).  Returns
    θ [rad], θ̇ [rad/s], f_out [N] (with the load-cell offset, at the sample's z) and the
    line stretch z + r·θ [m] at the sample instants."""
    n = tau_in.shape[0] - lead
    m = m.copy()            # the bristle state lives in m
    table, relax = plant_tables(p, m, dt / substeps)
    r = p[5]
    theta, theta_dot = np.empty(n), np.empty(n)
    f_out, stretch = np.empty(n), np.empty(n)
    th, w = theta0, theta_dot0
    e_v = z[0] + r * theta0 - m[8] - arm0
    lag = m[10] / dt
    for i in range(n):
        j = (i + lead) - lag
        if j <= 0.0:
            tau = tau_in[0]
        else:
            j0 = int(j)
            frac = j - j0
            tau = tau_in[j0] if j0 + 1 >= n + lead else \
                (1.0 - frac) * tau_in[j0] + frac * tau_in[j0 + 1]
        tau = saturate(tau, m)
        theta[i], theta_dot[i] = th, w
        f_out[i] = line_force(th, w, e_v, z[i], z_dot[i], p, m) + m[12]
        stretch[i] = z[i] + r * th
        zi, zdi, dz, dzd = z[i], z_dot[i], 0.0, 0.0
        if carriage_moves and n > 1:
            k = i if i + 1 < n else i - 1
            dz, dzd = z[k + 1] - z[k], z_dot[k + 1] - z_dot[k]
        for j in range(substeps):
            a = (j + 0.5) / substeps
            th, w, e_v = augmented_substep(th, w, e_v, tau, zi + a * dz, zdi + a * dzd, p, m,
                                           table, relax)
    return theta, theta_dot, f_out, stretch


@njit(cache=True, inline='always', error_model='numpy')
def saturate(tau, m):
    """Input saturation at ±τ_max (no effect while τ_max = inf)."""
    if tau > m[11]:
        return m[11]
    if tau < -m[11]:
        return -m[11]
    return tau
