"""An independent truth plant of the winch bench: Eq. 3 and what a real bench adds to it.

Written from the paper's equation, not from this project's kernels (it imports nothing from
`rths_nodes.motor_model`, `rths_nodes.actuator_mechanisms` or `rths_nodes.diagnosis`), so a
recording it writes is a test the diagnosis has not been tuned on.  The plant:

    I θ̈ = τ_a − r·f_line − r·k_motor·θ − b·θ̇ − c_q·θ̇|θ̇| − F_fric          (Eq. 3 + terms)
    e = z + r·θ − δ,   f_line = k_cable·e + c·ė + k_2·(e − e_v) + k_3·e³,   ė_v = (e − e_v)/τ_v
    f_out = f_line + f_0 + load-cell noise,   θ read by an encoder of `encoder_counts` per turn

with θ [rad], z [m] the carriage, τ_a [N m] the torque reaching the drum: the command held
over each sample (zero-order hold, as a DAC does), delayed by d [s] and clipped at ±τ_max.
With a slack length δ the line is tension-only (f_line = 0 while e ≤ 0).  Note k_motor
enters as Eq. 3 writes it, r·k_motor·θ (k_motor in N/rad as Table 1 prints it).

Friction laws (`law`), with the level L(v) = τ_c + τ_s·exp(−(v/v_s)²) (Stribeck when τ_s > 0):

    set_valued  F ∈ L(0)·[−1, 1] at rest (stick), L(|θ̇|)·sgn θ̇ in motion; velocity zero
                crossings and break-away instants are located inside the integration step
    tanh        F = L(|θ̇|)·tanh(θ̇/v_ε), the regularised law of many simulators
    dahl        dF/dt = σ_0·θ̇·(1 − F·sgn(θ̇)/L(|θ̇|))   (presliding: a spring σ_0 at reversal)
    lugre       ż_b = θ̇ − σ_0·|θ̇|·z_b/L(|θ̇|),  F = σ_0·z_b + σ_1·ż_b

Integration: classical fixed-step Runge–Kutta 4 with substeps per sample chosen from the
fastest rate of the plant (`substeps_for`), the carriage z(t), ż(t) evaluated analytically at
every stage.  The bench run (`excitation`): start at rest at zero torque with the line just
taut, ramp the torque to the operating point while the carriage is eased onto its motion, run
`settle_periods` whole periods of the periodic excitation so that transients decay, and only
then record `periods` periods.  Table-1 parameters are moved by up to ±`move` (uniform,
seeded) unless told otherwise.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from rths_nodes.bench_io import BenchRecording, write_bench_recording_csv

TABLE1 = {'inertia': 0.0403, 'viscous_damping': 20.033, 'coulomb_friction': 0.401,
          'cable_stiffness': 369282.43, 'motor_stiffness': 0.974, 'pulley_radius': 0.1143}
MOVED = ('inertia', 'viscous_damping', 'coulomb_friction', 'cable_stiffness', 'motor_stiffness')
LAWS = ('set_valued', 'tanh', 'dahl', 'lugre')
# the hidden mechanisms it simulates, by the library's names and parameter names
HIDDEN = {'coulomb_friction': ('delta_tau_c',), 'stribeck_friction': ('tau_s', 'v_s'),
          'viscous_friction': ('delta_b',), 'quadratic_friction': ('coefficient',),
          'cable_damping': ('coefficient',), 'cable_viscoelastic': ('k2', 'tau_v'),
          'slack': ('length',), 'stiffness_hardening': ('k3',), 'time_delay': ('delay',),
          'input_saturation': ('tau_max',), 'offset': ('f0',)}

DT = 1e-3              # sample interval [s]
PERIOD = 5.0           # excitation period [s]
RAMP = 3.0             # torque ramp from zero [s]
TAU_MEAN = 26.0        # operating torque [N m]
TAU_SPAN = 2.0         # multisine peak deviation [N m]
Z_AMPLITUDE = 0.02     # carriage peak displacement [m]
LOAD_CELL_NOISE = 0.5  # [N], standard deviation
CARRIAGE_NOISE = 2e-6  # [m], standard deviation
ENCODER_COUNTS = 2 ** 20  # counts per turn of the motor encoder
V_EPS = 2e-3           # tanh law regularisation speed [rad/s]
SIGMA0 = 2.0e4         # presliding stiffness of the Dahl and LuGre laws [N m/rad]
RK_STEP = 0.25         # h·(fastest rate) per RK4 substep [-]

# layout of the kernel's parameter vector
(I_, B_, TC_, KC_, KM_, R_, TS_, VS_, CQ_, CD_, K2_, TV_, DL_, SL_, K3_, DEL_, TMAX_, LAW_,
 VE_, S0_, S1_) = range(21)
N_P = 21


@dataclass
class Plant:
    """Parameters of one truth plant (units as in the module text)."""

    params: dict = field(default_factory=lambda: dict(TABLE1))
    hidden: dict = field(default_factory=dict)     # library name → {parameter: value}
    law: str = 'set_valued'
    v_eps: float = V_EPS
    sigma0: float = SIGMA0
    sigma1: float | None = None                    # LuGre damping; None: √(σ_0·I)

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f'unknown friction law {self.law!r}; known: {", ".join(LAWS)}')
        for name, values in self.hidden.items():
            if name not in HIDDEN:
                raise ValueError(f'the truth plant cannot hide {name!r}; it simulates '
                                 f'{", ".join(HIDDEN)}')
            bad = set(values) - set(HIDDEN[name])
            if bad:
                raise ValueError(f'{name}: unknown parameter(s) {", ".join(sorted(bad))} '
                                 f'(expected {", ".join(HIDDEN[name])})')
        missing = set(TABLE1) - set(self.params)
        if missing:
            raise ValueError(f'plant parameters missing: {", ".join(sorted(missing))}')

    def vector(self) -> np.ndarray:
        """The kernel's parameter vector."""
        p, h = self.params, self.hidden
        v = np.zeros(N_P)
        v[I_], v[KC_], v[KM_], v[R_] = (p['inertia'], p['cable_stiffness'],
                                         p['motor_stiffness'], p['pulley_radius'])
        v[B_] = max(p['viscous_damping'] + h.get('viscous_friction', {}).get('delta_b', 0.0),
                    0.0)
        v[TC_] = max(p['coulomb_friction'] +
                     h.get('coulomb_friction', {}).get('delta_tau_c', 0.0), 0.0)
        v[TS_] = h.get('stribeck_friction', {}).get('tau_s', 0.0)
        v[VS_] = h.get('stribeck_friction', {}).get('v_s', 1.0)
        v[CQ_] = h.get('quadratic_friction', {}).get('coefficient', 0.0)
        v[CD_] = h.get('cable_damping', {}).get('coefficient', 0.0)
        v[K2_] = h.get('cable_viscoelastic', {}).get('k2', 0.0)
        v[TV_] = h.get('cable_viscoelastic', {}).get('tau_v', 1.0)
        v[DL_] = h.get('slack', {}).get('length', 0.0)
        v[SL_] = 1.0 if 'slack' in h else 0.0
        v[K3_] = h.get('stiffness_hardening', {}).get('k3', 0.0)
        v[DEL_] = h.get('time_delay', {}).get('delay', 0.0)
        v[TMAX_] = h.get('input_saturation', {}).get('tau_max', np.inf)
        v[LAW_] = LAWS.index(self.law)
        v[VE_] = self.v_eps
        v[S0_] = self.sigma0
        v[S1_] = math.sqrt(self.sigma0 * v[I_]) if self.sigma1 is None else self.sigma1
        return v

    @property
    def offset(self) -> float:
        """Load-cell zero error f_0 [N]."""
        return float(self.hidden.get('offset', {}).get('f0', 0.0))


def moved_parameters(seed: int, move: float = 0.15, names=MOVED) -> dict:
    """Table 1 with each of `names` multiplied by 1 + U(−move, move) (seeded)."""
    rng = np.random.default_rng([seed, 15])
    out = dict(TABLE1)
    for name in names:
        out[name] = TABLE1[name] * (1.0 + rng.uniform(-move, move))
    return out


# ------------------------------------------------------------------ the plant's equations --
@njit(cache=True)
def _carriage(t, amp, freq, phase, ease):
    """Carriage position z [m] and speed ż [m/s] at time t [s]: a sum of sines eased in from
    rest over `ease` s (smoothstep of order 5)."""
    zs, zd = 0.0, 0.0
    for i in range(amp.shape[0]):
        w = 2.0 * math.pi * freq[i]
        zs += amp[i] * math.sin(w * t + phase[i])
        zd += amp[i] * w * math.cos(w * t + phase[i])
    if ease > 0.0 and t < ease:
        s = max(t, 0.0) / ease
        g = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
        dg = 30.0 * s * s * (1.0 - s) * (1.0 - s) / ease
        return g * zs, g * zd + dg * zs
    return zs, zd


@njit(cache=True)
def _level(v, p):
    """Friction level L(|v|) [N m]: Coulomb plus the Stribeck hump."""
    lev = p[TC_]
    if p[TS_] > 0.0:
        lev += p[TS_] * math.exp(-(v / p[VS_]) ** 2)
    return lev


@njit(cache=True)
def _line(theta, omega, ev, z, zd, p):
    """Line force [N] (without the load cell's zero error) and the stretch e [m]."""
    r = p[R_]
    e = z + r * theta - p[DL_]
    if p[SL_] > 0.5 and e <= 0.0:
        return 0.0, e
    f = p[KC_] * e + p[CD_] * (zd + r * omega) + p[K2_] * (e - ev) + p[K3_] * e * e * e
    if p[SL_] > 0.5 and f < 0.0:
        f = 0.0                       # a slack-capable line cannot push
    return f, e


@njit(cache=True)
def _rhs(theta, omega, ev, fz, tau, z, zd, direction, p):
    """Time derivatives (θ̇, ω̇, ė_v, ḟ_z) with the drum torque τ [N m].  fz is the friction
    state (Dahl: friction torque; LuGre: bristle deflection).  Set-valued law: `direction`
    is the sign of the sliding velocity held over the step."""
    f, e = _line(theta, omega, ev, z, zd, p)
    law = int(p[LAW_])
    dfz = 0.0
    if law == 0:
        fric = direction * _level(abs(omega), p)
    elif law == 1:
        fric = _level(abs(omega), p) * math.tanh(omega / p[VE_])
    elif law == 2:
        lev = _level(abs(omega), p)
        sgn = 1.0 if omega > 0.0 else (-1.0 if omega < 0.0 else 0.0)
        dfz = p[S0_] * omega * (1.0 - fz * sgn / lev) if lev > 0.0 else 0.0
        fric = fz
    else:
        lev = _level(abs(omega), p)
        dfz = omega - (p[S0_] * abs(omega) * fz / lev if lev > 0.0 else 0.0)
        fric = p[S0_] * fz + p[S1_] * dfz
    r = p[R_]
    domega = (tau - r * f - r * p[KM_] * theta - p[B_] * omega
              - p[CQ_] * omega * abs(omega) - fric) / p[I_]
    dev = (e - ev) / p[TV_] if p[K2_] > 0.0 else 0.0
    return omega, domega, dev, dfz


@njit(cache=True)
def _rk4(state, t, h, tau, direction, p, amp, freq, phase, ease):
    """One classical Runge–Kutta-4 step of length h [s] from `state` (θ, ω, e_v, f_z)."""
    x0, x1, x2, x3 = state[0], state[1], state[2], state[3]
    z, zd = _carriage(t, amp, freq, phase, ease)
    a0, a1, a2, a3 = _rhs(x0, x1, x2, x3, tau, z, zd, direction, p)
    z, zd = _carriage(t + 0.5 * h, amp, freq, phase, ease)
    b0, b1, b2, b3 = _rhs(x0 + 0.5 * h * a0, x1 + 0.5 * h * a1, x2 + 0.5 * h * a2,
                          x3 + 0.5 * h * a3, tau, z, zd, direction, p)
    c0, c1, c2, c3 = _rhs(x0 + 0.5 * h * b0, x1 + 0.5 * h * b1, x2 + 0.5 * h * b2,
                          x3 + 0.5 * h * b3, tau, z, zd, direction, p)
    z, zd = _carriage(t + h, amp, freq, phase, ease)
    d0, d1, d2, d3 = _rhs(x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3, tau, z, zd,
                          direction, p)
    out = np.empty(4)
    out[0] = x0 + h / 6.0 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
    out[1] = x1 + h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
    out[2] = x2 + h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    out[3] = x3 + h / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
    return out


@njit(cache=True)
def _static_torque(state, t, tau, p, amp, freq, phase, ease):
    """Net torque on the drum at rest [N m], friction excluded (what friction must hold)."""
    z, zd = _carriage(t, amp, freq, phase, ease)
    f, _ = _line(state[0], 0.0, state[2], z, zd, p)
    return tau - p[R_] * f - p[R_] * p[KM_] * state[0]


@njit(cache=True)
def _relax_at_rest(state, h, t, p, amp, freq, phase, ease):
    """Advance only the Maxwell arm over h while the drum sticks (θ, ω fixed)."""
    if p[K2_] > 0.0:
        z, _ = _carriage(t + h, amp, freq, phase, ease)
        e = z + p[R_] * state[0] - p[DL_]
        state[2] = e + (state[2] - e) * math.exp(-h / p[TV_])
    return state


@njit(cache=True)
def _advance_set_valued(state, mode, t, h, tau, p, amp, freq, phase, ease):
    """Advance the set-valued-friction plant by h from t.  mode: 0 stuck, ±1 sliding with
    that sign.  Velocity reversals and break-away are located inside the step by bisection.
    Returns (state, mode)."""
    remaining = h
    now = t
    for _ in range(8):                      # a few mode changes per step at most
        if remaining <= 0.0:
            break
        if mode == 0:
            ts0 = _static_torque(state, now, tau, p, amp, freq, phase, ease)
            stick = _level(0.0, p)
            if abs(ts0) > stick:
                mode = 1 if ts0 > 0.0 else -1
                continue
            trial = _relax_at_rest(state.copy(), remaining, now, p, amp, freq, phase, ease)
            ts1 = _static_torque(trial, now + remaining, tau, p, amp, freq, phase, ease)
            if abs(ts1) <= stick:
                return trial, 0
            lo, hi = 0.0, remaining          # break-away inside: bisect on |T_s| = L(0)
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                s = _relax_at_rest(state.copy(), mid, now, p, amp, freq, phase, ease)
                if abs(_static_torque(s, now + mid, tau, p, amp, freq, phase, ease)) <= stick:
                    lo = mid
                else:
                    hi = mid
            state = _relax_at_rest(state, hi, now, p, amp, freq, phase, ease)
            now += hi
            remaining -= hi
            mode = 1 if ts1 > 0.0 else -1
            continue
        trial = _rk4(state, now, remaining, tau, float(mode), p, amp, freq, phase, ease)
        if trial[1] * mode >= 0.0:
            return trial, mode
        lo, hi = 0.0, remaining              # the velocity reaches zero inside: bisect
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            s = _rk4(state, now, mid, tau, float(mode), p, amp, freq, phase, ease)
            if s[1] * mode > 0.0:
                lo = mid
            else:
                hi = mid
        state = _rk4(state, now, hi, tau, float(mode), p, amp, freq, phase, ease)
        state[1] = 0.0
        now += hi
        remaining -= hi
        mode = 0
    return state, mode


@njit(cache=True)
def simulate(tau_cmd, dt, substeps, p, amp, freq, phase, ease, theta0):
    """Run the plant from rest at θ0 [rad] over the held command τ_cmd [N m] (one value per
    sample interval dt [s]).  Returns θ [rad], θ̇ [rad/s], f_line [N], z [m] at the sample
    instants t_i = i·dt (the state at the start of interval i)."""
    n = tau_cmd.shape[0]
    theta = np.empty(n)
    omega = np.empty(n)
    force = np.empty(n)
    zs = np.empty(n)
    state = np.zeros(4)
    state[0] = theta0
    z0, _ = _carriage(0.0, amp, freq, phase, ease)
    state[2] = z0 + p[R_] * theta0 - p[DL_]          # Maxwell arm relaxed
    h = dt / substeps
    lag = p[DEL_]
    mode = 0
    for i in range(n):
        t = i * dt
        z, zd = _carriage(t, amp, freq, phase, ease)
        theta[i], omega[i], zs[i] = state[0], state[1], z
        force[i], _ = _line(state[0], state[1], state[2], z, zd, p)
        for j in range(substeps):
            ts = t + j * h
            k = int(math.floor((ts - lag) / dt + 1e-9))   # the command the drum sees
            tau = tau_cmd[k] if k >= 0 else 0.0
            if tau > p[TMAX_]:
                tau = p[TMAX_]
            elif tau < -p[TMAX_]:
                tau = -p[TMAX_]
            if int(p[LAW_]) == 0:
                state, mode = _advance_set_valued(state, mode, ts, h, tau, p, amp, freq,
                                                  phase, ease)
            else:
                state = _rk4(state, ts, h, tau, 0.0, p, amp, freq, phase, ease)
    return theta, omega, force, zs


def substeps_for(plant: Plant, dt: float, omega_max: float = 1.0) -> int:
    """RK4 substeps per sample so that h·(fastest rate of the plant) ≤ RK_STEP: the poles of
    the linearised drum (every spring and damper it feels, the presliding stiffness of the
    Dahl and LuGre laws included), the friction law's own rate at speeds up to omega_max
    [rad/s], and the Maxwell arm's relaxation."""
    v = plant.vector()
    r, inertia = v[R_], v[I_]
    stiff = r * r * (v[KC_] + v[K2_] + 3.0 * v[K3_] * 0.01 ** 2) + r * v[KM_]
    damp = v[B_] + r * r * v[CD_] + 2.0 * v[CQ_] * omega_max
    level = v[TC_] + v[TS_]
    friction_rate = 0.0
    if plant.law == 'tanh':
        damp += level / v[VE_]
    elif plant.law in ('dahl', 'lugre'):
        stiff += v[S0_]
        friction_rate = v[S0_] * omega_max / max(level, 1e-9)
        if plant.law == 'lugre':
            damp += v[S1_]
    poles = np.roots([inertia, damp, stiff])
    rate = max(float(np.max(np.abs(poles))), friction_rate,
               1.0 / v[TV_] if v[K2_] > 0 else 0.0)
    if plant.hidden.get('stribeck_friction'):
        rate = max(rate, omega_max / plant.hidden['stribeck_friction']['v_s'])
    return int(min(max(math.ceil(dt * rate / RK_STEP), 2), 2000))


# -------------------------------------------------------------------------- the bench run --
@dataclass
class BenchRun:
    """What the bench does: excitation, carriage, record length, sensors."""

    seed: int = 0
    moving: bool = False
    periods: int = 3
    settle_periods: int = 1
    record_ramp: bool = False
    top_line: float = 1.2             # [Hz] the multisine's highest line (every 1/PERIOD)
    load_cell_noise: float = LOAD_CELL_NOISE
    encoder_counts: int | None = ENCODER_COUNTS
    encoder_noise: float = 0.0        # [rad], white, before quantisation (sin/cos jitter)
    carriage_noise: float = CARRIAGE_NOISE


def excitation(run: BenchRun):
    """Torque command [N m] per sample over ramp, settling and record; the carriage's sine
    amplitudes [m], frequencies [Hz] and phases [rad] (empty: fixed carriage); the index of
    the first recorded sample."""
    rng = np.random.default_rng([run.seed, 9])
    n_ramp = int(round(RAMP / DT))
    n_per = int(round(PERIOD / DT))
    k = np.arange(1, int(round(run.top_line * PERIOD)) + 1)   # 0.2 Hz … top_line
    ph = rng.uniform(0.0, 2.0 * np.pi, k.size)
    t_per = np.arange(n_per) * DT
    ms = np.sin(2 * np.pi * np.outer(t_per, k) / PERIOD + ph).sum(axis=1)
    ms *= TAU_SPAN / np.max(np.abs(ms))
    ramp = np.linspace(0.0, TAU_MEAN + ms[0], n_ramp, endpoint=False)
    tau = np.concatenate([ramp, np.tile(TAU_MEAN + ms, run.settle_periods + run.periods)])
    if run.moving:
        freq = np.array([0.2, 0.4, 0.6])
        zph = rng.uniform(0.0, 2.0 * np.pi, 3)
        tt = np.arange(n_per) * DT
        shape = np.sin(2 * np.pi * np.outer(tt, freq) + zph).sum(axis=1)
        amp = np.full(3, Z_AMPLITUDE / np.max(np.abs(shape)))
        # periodic in t − RAMP: shift the phases so that t = RAMP is phase zero
        phase = zph - 2 * np.pi * freq * RAMP
    else:
        amp = freq = phase = np.zeros(0)
    start = 0 if run.record_ramp else n_ramp + run.settle_periods * n_per
    return tau, amp, freq, phase, start


def generate(name: str, plant: Plant, run: BenchRun) -> BenchRecording:
    """Simulate the bench run on the plant; return the recording the sensors give (noise,
    encoder quantisation, load-cell zero error) from the first recorded sample on."""
    tau, amp, freq, phase, start = excitation(run)
    omega_max = 2 * np.pi * 0.6 * Z_AMPLITUDE / plant.params['pulley_radius'] * 2.0 \
        if run.moving else 0.05
    substeps = substeps_for(plant, DT, omega_max)
    theta0 = plant.hidden.get('slack', {}).get('length', 0.0) / plant.params['pulley_radius']
    theta, _, force, z = simulate(tau, DT, substeps, plant.vector(), amp, freq, phase,
                                  RAMP if run.moving else 0.0, theta0)
    rng = np.random.default_rng([run.seed, 27])
    sl = slice(start, None)
    n = tau.size - start
    t = np.arange(n) * DT
    f_out = force[sl] + plant.offset + run.load_cell_noise * rng.standard_normal(n)
    th = theta[sl] + run.encoder_noise * rng.standard_normal(n)
    if run.encoder_counts:
        q = 2 * np.pi / run.encoder_counts
        th = q * np.round(th / q)
    zr = z[sl] + run.carriage_noise * rng.standard_normal(n) if run.moving else None
    return BenchRecording(name, t, tau[sl].copy(), f_out, th, zr)


def write(name: str, plant: Plant, run: BenchRun, directory: str) -> str:
    """Generate and write the recording as bench CSV in `directory`; returns the path."""
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, f'{name}.csv')
    rec = generate(name, plant, run)
    rec.path = path
    write_bench_recording_csv(rec, path)
    return path


def case_plant(hidden: dict, seed: int, law: str = 'set_valued', move: float = 0.15) -> Plant:
    """The plant of a concealed-effect case: `hidden` mechanisms (library names), Table-1
    parameters moved by up to ±move (seed), friction law `law`."""
    params = moved_parameters(seed, move) if move > 0 else dict(TABLE1)
    return Plant(params, {k: dict(v) for k, v in hidden.items()}, law)
