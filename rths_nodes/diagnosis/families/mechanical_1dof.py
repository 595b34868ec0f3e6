"""The `mechanical_1dof` family: m·q̈ = g·u − k·q − c·q̇ − F_c·sgn(q̇) − offset + mechanisms.

q [m or rad], u the input [V, N, N m …], g the input gain [N/unit], m the mass [kg or kg m²].
Any nominal term may be absent (null or omitted).  The output is q·output_gain
(`output: position`) or q̇ (`output: velocity`).

Evaluation:
  simulation        open-loop simulation from rest.  The linear part m·q̈ + c·q̇ + k·q = F is
                    discretised exactly (matrix exponential, `discretise`) with the input
                    held as the recording implies (`input_hold`): zero-order hold (default:
                    a command written by a digital controller through a DAC stays constant
                    until the next sample) or first-order hold (`foh`: an input sampled from
                    a continuous signal, e.g. a measured force, is linear between samples).
                    Friction, the cubic spring and the offset are forces held over each
                    substep, added to the exact linear propagation; the number of substeps
                    follows the model's poles (`auto_substeps`): one when nothing is held,
                    more where the bristle or tanh pole demands, at least four while
                    set-valued friction can stick.
  inverse_dynamics  for closed-loop recordings that cannot be simulated open loop: the measured
                    q is low-pass filtered (zero-phase Butterworth at `derivative_cutoff` [Hz])
                    and differentiated; the model force m·q̈ + … is compared with g·u (+ a
                    recorded external force), both through the same filter.  The residual is
                    in force units.

Friction laws.  The nominal F_c·sgn(q̇) is set-valued (the paper's law: stick while the other
forces are within ±F_c).  `regularised_friction` replaces sgn by tanh(q̇/v_r);
`presliding_friction` replaces it by the LuGre bristle (Dahl's model when the damping is 0):
F = σ0·z + σ1·ż, ż = q̇ − σ0·|q̇|/g(q̇)·z, with g(q̇) the friction level (Coulomb + Stribeck +
quadratic), so that below breakaway the contact is a spring of stiffness σ0.

Mechanisms: coulomb_friction {coefficient [N]}, stribeck_friction {f_s [N], v_s [unit/s]},
presliding_friction {stiffness σ0 [N/unit], damping σ1 [N s/unit]}, regularised_friction
{speed v_r [unit/s]}, viscous_friction {coefficient [N s/unit]}, quadratic_friction
{coefficient [N s²/unit²]}, stiffness_hardening {k3 [N/unit³]}, time_delay {delay [s]},
input_saturation {u_max [unit of u]}, offset {value [N]}.  Coefficients add to the nominal
term of the same kind.

Model YAML::

    mechanical_1dof:
      mass: 95.1            # m [kg]
      gain: 35.15           # g [N/V]
      stiffness: null       # k [N/m], absent
      viscous: 203.5        # c [N s/m]
      coulomb: null         # F_c [N], absent
      offset: -3.16         # [N]
      output: position      # position | velocity
      output_gain: 1.0      # y = output_gain·q (position output)
      evaluation: inverse_dynamics    # or simulation
      derivative_cutoff: 15.0         # [Hz], inverse dynamics only
      input_hold: zoh                 # zoh | foh, simulation only
      substeps: auto                  # or a fixed number per sample, simulation only
      calibrate: [mass, viscous, offset]   # nominal terms re-estimated with every fit
      signals:              # where the recording keeps t, u, q (MAT variable or MAT:column)
        time: t
        input: vir
        output: qm
        external_force: pulses_N      # optional, added to g·u [N]
      mechanisms: {coulomb_friction: {coefficient: 20.4}}     # written by `rths diagnose`

Recordings: MATLAB .mat files (scipy.io.loadmat) with the named variables, a column of a matrix
as `data:3` (0-based), or CSV with a header naming the columns.
"""
from __future__ import annotations

import logging
import os

import numpy as np
import scipy.io
from numba import njit
from scipy.linalg import expm
from scipy.signal import butter, sosfiltfilt

from rths_nodes.actuator_mechanisms import (KAPPA, MAX_SUBSTEPS, bristle_relax, held_friction,
                                            substeps_from_rate)
from rths_nodes.diagnosis.families import Dataset, ModelFamily, Prediction
from rths_nodes.diagnosis.mechanisms import ParameterSpec

logger = logging.getLogger(__name__)

TERMS = ('mass', 'gain', 'stiffness', 'viscous', 'coulomb', 'offset')
SETTINGS = ('output', 'output_gain', 'evaluation', 'derivative_cutoff', 'calibrate', 'signals',
            'mechanisms', 'substeps', 'input_hold')
PARAMS = {
    'coulomb_friction': ('coefficient',),
    'stribeck_friction': ('f_s', 'v_s'),
    'presliding_friction': ('stiffness', 'damping'),
    'regularised_friction': ('speed',),
    'viscous_friction': ('coefficient',),
    'quadratic_friction': ('coefficient',),
    'stiffness_hardening': ('k3',),
    'time_delay': ('delay',),
    'input_saturation': ('u_max',),
    'offset': ('value',),
}
# layout of the kernel vector (`_terms`), one name per slot
MASS, GAIN, STIFFNESS, VISCOUS, COULOMB, OFFSET, F_S, V_S, C_Q, K3, U_MAX, SIGMA0, SIGMA1, \
    V_REG = range(14)
EVENT_SUBSTEPS = 4    # substeps per sample while set-valued friction acts (stick instants)


def _terms(nominal: dict, mechanisms: dict) -> np.ndarray:
    """Kernel vector in slot order MASS … V_REG (see the constants)."""
    mech = {(n, k): float(v) for n, d in mechanisms.items() for k, v in d.items()}
    v = np.zeros(14)
    v[MASS], v[GAIN] = nominal['mass'], nominal['gain']
    v[STIFFNESS] = nominal.get('stiffness') or 0.0
    v[VISCOUS] = (nominal.get('viscous') or 0.0) + mech.get(('viscous_friction', 'coefficient'),
                                                            0.0)
    v[COULOMB] = (nominal.get('coulomb') or 0.0) + mech.get(('coulomb_friction', 'coefficient'),
                                                            0.0)
    v[OFFSET] = (nominal.get('offset') or 0.0) + mech.get(('offset', 'value'), 0.0)
    v[F_S] = mech.get(('stribeck_friction', 'f_s'), 0.0)
    v[V_S] = mech.get(('stribeck_friction', 'v_s'), 1.0)
    v[C_Q] = mech.get(('quadratic_friction', 'coefficient'), 0.0)
    v[K3] = mech.get(('stiffness_hardening', 'k3'), 0.0)
    v[U_MAX] = mech.get(('input_saturation', 'u_max'), np.inf)
    v[SIGMA0] = mech.get(('presliding_friction', 'stiffness'), 0.0)
    v[SIGMA1] = mech.get(('presliding_friction', 'damping'), 0.0)
    v[V_REG] = mech.get(('regularised_friction', 'speed'), 0.0)
    return v


def _delayed(u: np.ndarray, delay: float, dt: float) -> np.ndarray:
    """u(t − delay) by linear interpolation, held at u[0] before the start."""
    if delay <= 0.0:
        return u
    idx = np.arange(u.shape[0]) - delay / dt
    return np.interp(idx, np.arange(u.shape[0]), u, left=u[0])


def fastest_rate(v: np.ndarray) -> float:
    """Largest rate [1/s] the substep must resolve: the poles of m·s² + c·s + k, and where
    friction is presliding or regularised, the bristle's (k + σ0, c + σ1) poles and the slope
    of the tanh law (F_c + F_s)/(v_r·m), which are held explicitly over a substep."""
    m, k, c = v[MASS], v[STIFFNESS], v[VISCOUS]
    rate = float(np.max(np.abs(np.roots([m, c, k])))) if (k or c) else 0.0
    level = max(v[COULOMB] + v[F_S], 0.0)
    if v[SIGMA0] > 0.0 and level > 0.0:
        rate = max(rate, float(np.max(np.abs(np.roots([m, c + v[SIGMA1], k + v[SIGMA0]])))))
    elif v[V_REG] > 0.0 and level > 0.0:
        rate = max(rate, level / (v[V_REG] * m))
    return rate


def auto_substeps(v: np.ndarray, dt: float) -> int:
    """Substeps per sample from the model's poles: the linear part is propagated exactly, so
    its poles only matter where a force is held explicitly over a substep (friction, k3, an
    offset): |pole|·h ≤ KAPPA; at least EVENT_SUBSTEPS while set-valued friction can stick
    (its stick instant is resolved to a substep), at most MAX_SUBSTEPS."""
    explicit = (v[COULOMB] + v[F_S] > 0.0 or v[C_Q] > 0.0 or v[K3] > 0.0)
    if not explicit:
        return 1
    set_valued = v[SIGMA0] <= 0.0 and v[V_REG] <= 0.0
    return substeps_from_rate(fastest_rate(v), dt, EVENT_SUBSTEPS if set_valued else 1)


def discretise(v: np.ndarray, h: float) -> np.ndarray:
    """Exact discretisation of m·q̈ + c·q̇ + k·q = F over a substep h [s] for a force that is
    linear in time, F(t) = F0 + Ḟ·t (first-order hold; Ḟ = 0 is the zero-order hold).
    Returns the (2, 4) array [Φ | Γ0 | Γ1]: x(h) = Φ·x(0) + Γ0·F0 + Γ1·Ḟ, x = (q, q̇).
    From the matrix exponential of the augmented generator [[A, B, 0], [0, 0, 1], [0, 0, 0]]."""
    m, k, c = v[MASS], v[STIFFNESS], v[VISCOUS]
    gen = np.zeros((4, 4))
    gen[0, 1] = 1.0
    gen[1, 0], gen[1, 1], gen[1, 2] = -k / m, -c / m, 1.0 / m
    gen[2, 3] = 1.0
    return np.ascontiguousarray(expm(gen * h)[0:2, :])


def substep_tables(v: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """`discretise` for substeps·2^j substeps per sample interval dt [s], j = 0 … while
    ≤ MAX_SUBSTEPS when presliding friction may refine them, else j = 0 only."""
    counts = [substeps]
    while v[SIGMA0] > 0.0 and counts[-1] * 2 <= MAX_SUBSTEPS:
        counts.append(counts[-1] * 2)
    return np.stack([discretise(v, dt / c) for c in counts])


@njit(cache=True)
def _level(v, w):
    """Friction level g(q̇) ≥ 0 [N]: Coulomb + Stribeck + quadratic."""
    level = v[COULOMB] + v[C_Q] * w * w
    if v[F_S] > 0.0:
        level += v[F_S] * np.exp(-(w / v[V_S]) ** 2)
    return max(level, 0.0)


@njit(cache=True, nogil=True)     # the diagnosis simulates its datasets in threads
def simulate_1dof(u, dt, substeps, v, pg, first_order):
    """Open-loop simulation from rest.  Returns (q, q̇) at the sample instants.

    The linear part (m, c, k) is propagated exactly with the discretisation pg[j] of one of
    substeps·2^j substeps per sample (`discretise`; pg has one table per level j), the
    input force g·u held (zero-order) or interpolated linearly between
    samples (first_order); friction, the cubic spring and the offset are held over each
    substep.  Friction is set-valued (stick while the other forces are within ±g(q̇), a
    substep that would reverse the speed ends at rest), regularised (g·tanh(q̇/v_r)) or
    presliding (LuGre: F = σ0·z + σ1·ż, ż = q̇ − σ0·|q̇|/g·z, the bristle force taken at the
    substep's midpoint — speed and bristle from a predictor substep — so that the splitting
    is second order and does not energise the bristle spring).

    Presliding friction refines the substeps per sample interval where the bristle demands:
    its relaxation rate σ0·|q̇|/g grows with speed, and the interval is cut into the fewest
    substeps·2^j (j < len(pg)) that keep rate·h ≤ KAPPA."""
    n = u.shape[0]
    levels = pg.shape[0]
    g, k, off, k3, umax = v[GAIN], v[STIFFNESS], v[OFFSET], v[K3], v[U_MAX]
    sigma0, sigma1, vreg = v[SIGMA0], v[SIGMA1], v[V_REG]
    q = np.empty(n)
    qd = np.empty(n)
    x, w, zb = 0.0, 0.0, 0.0
    for i in range(n):
        q[i] = x
        qd[i] = w
        u0 = min(max(u[i], -umax), umax)
        u1 = u0
        if first_order and i + 1 < n:
            u1 = min(max(u[i + 1], -umax), umax)
        rate = g * (u1 - u0) / dt               # Ḟ of the input force [N/s]
        j, count = 0, substeps
        if sigma0 > 0.0 and levels > 1:
            need = dt * sigma0 * abs(w) / (max(_level(v, w), 1e-300) * KAPPA)
            while count < need and j + 1 < levels:
                j += 1
                count *= 2
        h = dt / count
        for s in range(count):
            other = g * (u0 + (u1 - u0) * s / count) - k3 * x * x * x - off
            level = _level(v, w)
            set_valued = False
            if level == 0.0:
                fric = 0.0
            elif sigma0 > 0.0 or vreg > 0.0:
                # predictor: the substep with the friction of its start, then the friction at
                # the predicted midpoint (mean speed of the predicted substep)
                fric = held_friction(w, level, zb, h, sigma0, sigma1, vreg)
                force = other - fric
                x_p = pg[j, 0, 0] * x + pg[j, 0, 1] * w + pg[j, 0, 2] * force + pg[j, 0, 3] * rate
                speed = (x_p - x) / h
                level = _level(v, speed)
                fric = held_friction(speed, level, zb, h, sigma0, sigma1, vreg)
            else:
                set_valued = True
                if w == 0.0:
                    if abs(other - k * x) <= level:
                        continue           # stick
                    fric = level if other - k * x > 0.0 else -level
                else:
                    fric = level if w > 0.0 else -level
            force = other - fric
            x_new = pg[j, 0, 0] * x + pg[j, 0, 1] * w + pg[j, 0, 2] * force + pg[j, 0, 3] * rate
            w_new = pg[j, 1, 0] * x + pg[j, 1, 1] * w + pg[j, 1, 2] * force + pg[j, 1, 3] * rate
            if set_valued:
                moving = w if w != 0.0 else fric
                if w_new * moving < 0.0:
                    w_new = 0.0        # friction stops the mass inside this substep
            elif sigma0 > 0.0 and level > 0.0:
                zb = bristle_relax(zb, x_new - x, level, sigma0)
            x, w = x_new, w_new
    return q, qd


@njit(cache=True)
def presliding_force(qd, dt, level, sigma0, sigma1):
    """LuGre friction force [N] along a measured speed record q̇ [unit/s] (inverse dynamics):
    the bristle starts relaxed and follows each interval's displacement exactly."""
    n = qd.shape[0]
    out = np.empty(n)
    z = 0.0
    for i in range(n):
        travel = qd[i] * dt
        if level[i] > 0.0:
            z_new = bristle_relax(z, travel, level[i], sigma0)
        else:
            z_new = 0.0
        out[i] = sigma0 * z + sigma1 * (z_new - z) / dt
        z = z_new
    return out


class Mechanical1DofFamily(ModelFamily):
    """One mass on a line: u in, q (or q̇) out, simulated or in inverse-dynamics form."""

    name = 'mechanical_1dof'
    supported = tuple(PARAMS)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        s = self.settings
        self.output = s.get('output', 'position')
        self.evaluation = s.get('evaluation', 'simulation')
        if self.output not in ('position', 'velocity'):
            raise ValueError(f'{self.source}: output must be position or velocity, '
                             f'got {self.output!r}')
        if self.evaluation not in ('simulation', 'inverse_dynamics'):
            raise ValueError(f'{self.source}: evaluation must be simulation or '
                             f'inverse_dynamics, got {self.evaluation!r}')
        self.output_gain = float(s.get('output_gain', 1.0))
        self.cutoff = float(s.get('derivative_cutoff', 15.0))
        substeps = s.get('substeps', 'auto')
        if substeps != 'auto' and not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f'{self.source}: substeps must be auto or an integer >= 1, '
                             f'got {substeps!r}')
        self.substeps = substeps
        self.input_hold = s.get('input_hold', 'zoh')
        if self.input_hold not in ('zoh', 'foh'):
            raise ValueError(f'{self.source}: input_hold must be zoh or foh, '
                             f'got {self.input_hold!r}')
        self.signals = dict(s.get('signals') or {'time': 't', 'input': 'u', 'output': 'q'})
        for key in ('time', 'input', 'output'):
            if key not in self.signals:
                raise ValueError(f'{self.source}: signals needs {key!r}')
        if self.nominal.get('mass') is None or self.nominal['mass'] <= 0:
            raise ValueError(f'{self.source}: mass must be given and > 0')
        if self.nominal.get('gain') is None:
            raise ValueError(f'{self.source}: gain must be given')
        if self.evaluation == 'inverse_dynamics':
            self.primary = 'force'
            self.units = {'force': 'N'}
        else:
            self.primary = 'velocity' if self.output == 'velocity' else 'position'
            self.units = {self.primary: 'unit/s' if self.output == 'velocity' else 'unit'}

    @classmethod
    def from_document(cls, doc, source):
        body = doc['mechanical_1dof']
        if not isinstance(body, dict):
            raise ValueError(f'{source}: mechanical_1dof must be a mapping')
        unknown = set(body) - set(TERMS) - set(SETTINGS)
        if unknown:
            raise ValueError(f'{source}: unknown key(s) under mechanical_1dof: '
                             f'{", ".join(sorted(unknown))}')
        nominal = {}
        for key in TERMS:
            value = body.get(key)
            if value is not None:
                value = float(value)
                if not np.isfinite(value):
                    raise ValueError(f'{source}: mechanical_1dof.{key} = {value} is not finite')
                if key in ('mass', 'stiffness', 'viscous', 'coulomb') and value < 0:
                    raise ValueError(f'{source}: mechanical_1dof.{key} must be >= 0, '
                                     f'got {value}')
            nominal[key] = value
        mechanisms = body.get('mechanisms') or {}
        for name, values in mechanisms.items():
            if name not in PARAMS:
                raise ValueError(f'{source}: mechanisms.{name}: not a mechanism this family '
                                 f'represents ({", ".join(PARAMS)})')
            bad = set(values) - set(PARAMS[name])
            if bad:
                raise ValueError(f'{source}: mechanisms.{name}: unknown parameter(s) '
                                 f'{", ".join(sorted(bad))}')
        settings = {k: body[k] for k in SETTINGS if k in body}
        calibrate = body.get('calibrate', [])
        for name in calibrate:
            if nominal.get(name) is None:
                raise ValueError(f'{source}: calibrate names {name!r}, which is absent')
        return cls(nominal, mechanisms, calibrate, settings, source)

    def to_document(self, nominal, mechanisms):
        body = {k: (None if nominal.get(k) is None else float(nominal[k])) for k in TERMS}
        for key in ('output', 'output_gain', 'evaluation', 'derivative_cutoff', 'signals',
                    'calibrate', 'input_hold', 'substeps'):
            if key in self.settings:
                body[key] = self.settings[key]
        if mechanisms:
            body['mechanisms'] = {m: {k: float(v) for k, v in d.items()}
                                  for m, d in mechanisms.items()}
        return {'mechanical_1dof': body}

    # --- data -----------------------------------------------------------------------------
    def _signal(self, path, table, spec, role, required=True):
        name, _, column = str(spec).partition(':')
        if name not in table:
            if not required:
                return None
            raise ValueError(f'{path}: no variable {name!r} for the {role} signal '
                             f'(has {", ".join(k for k in table if not k.startswith("__"))})')
        value = np.asarray(table[name], dtype=float)
        if column:
            if value.ndim != 2 or int(column) >= value.shape[1]:
                raise ValueError(f'{path}: {name!r} has shape {value.shape}, no column {column}')
            value = value[:, int(column)]
        value = value.ravel()
        bad = np.flatnonzero(~np.isfinite(value))
        if bad.size:
            raise ValueError(f'{path}: {role} signal {spec!r} is not finite at sample '
                             f'{int(bad[0])} (row {int(bad[0]) + 1})')
        return value

    def load(self, path: str) -> Dataset:
        path = os.fspath(path)
        if path.endswith('.mat'):
            try:
                table = scipy.io.loadmat(path)
            except (OSError, ValueError) as exc:
                raise ValueError(f'{path}: cannot read MAT file: {exc}') from exc
        elif path.endswith('.csv'):
            try:
                arr = np.genfromtxt(path, delimiter=',', names=True)
            except (OSError, ValueError) as exc:
                raise ValueError(f'{path}: cannot read CSV: {exc}') from exc
            table = {n: arr[n] for n in arr.dtype.names}
        else:
            raise ValueError(f'{path}: mechanical_1dof reads .mat or .csv recordings')
        t = self._signal(path, table, self.signals['time'], 'time')
        u = self._signal(path, table, self.signals['input'], 'input')
        y = self._signal(path, table, self.signals['output'], 'output')
        ext = None
        if 'external_force' in self.signals:
            ext = self._signal(path, table, self.signals['external_force'], 'external force',
                               required=False)
        if not (t.shape == u.shape == y.shape):
            raise ValueError(f'{path}: time, input and output have lengths {t.size}, {u.size}, '
                             f'{y.size}')
        dts = np.diff(t)
        dt = float(np.median(dts))
        bad = np.flatnonzero(np.abs(dts - dt) > 0.05 * dt)
        if dt <= 0 or bad.size:
            i = int(bad[0]) + 1 if bad.size else 0
            raise ValueError(f'{path}: time is not uniformly sampled at sample {i} (row {i + 1})')
        inputs = {'u': u}
        if ext is not None:
            inputs['external_force'] = ext
        if self.evaluation == 'inverse_dynamics':
            sos = butter(4, self.cutoff, fs=1.0 / dt, output='sos')
            qf = sosfiltfilt(sos, y / self.output_gain)
            inputs['q'] = qf
            inputs['q_dot'] = np.gradient(qf, dt)
            inputs['q_ddot'] = np.gradient(inputs['q_dot'], dt)
            inputs['sos'] = sos
            force = self.nominal['gain'] * u + (ext if ext is not None else 0.0)
            measured = {'force': sosfiltfilt(sos, force)}
            inputs['force_raw'] = force
        else:
            measured = {self.primary: y}
        return Dataset(path, t - t[0], dt, measured, inputs, {'external_force': ext is not None})

    # --- model ----------------------------------------------------------------------------
    def simulate(self, ds, nominal, mechanisms):
        v = _terms(nominal, mechanisms)
        delay = float(mechanisms.get('time_delay', {}).get('delay', 0.0))
        u = _delayed(ds.inputs['u'], delay, ds.dt)
        if self.evaluation == 'inverse_dynamics':
            q, qd, qdd = ds.inputs['q'], ds.inputs['q_dot'], ds.inputs['q_ddot']
            u_eff = np.clip(u, -v[U_MAX], v[U_MAX])
            level = np.maximum(v[COULOMB] + v[F_S] * np.exp(-(qd / v[V_S]) ** 2) +
                               v[C_Q] * qd * qd, 0.0)
            if v[SIGMA0] > 0.0:
                friction = presliding_force(np.ascontiguousarray(qd), ds.dt, level, v[SIGMA0],
                                            v[SIGMA1])
            elif v[V_REG] > 0.0:
                friction = level * np.tanh(qd / v[V_REG])
            else:
                friction = level * np.sign(qd)
            model = (v[MASS] * qdd + v[STIFFNESS] * q + v[K3] * q ** 3 + friction +
                     v[VISCOUS] * qd + v[OFFSET])
            g = v[GAIN]
            # u enters the measured side; a delay or clipping changes it there
            correction = g * (u_eff - ds.inputs['u'])
            if np.any(correction):
                correction = sosfiltfilt(ds.inputs['sos'], correction)
            # the nominal gain may be re-fitted: measured side was built with the file's gain
            gain_change = (g - self.nominal['gain']) * ds.inputs['u']
            if np.any(gain_change):
                gain_change = sosfiltfilt(ds.inputs['sos'], gain_change)
            outputs = {'force': model - correction - gain_change}
            regress = {'velocity': qd, 'position': q, 'acceleration': qdd,
                       'force [N]': ds.measured['force'], 'input': ds.inputs['u']}
        else:
            substeps = self.substeps_for(v, ds.dt)
            pg = substep_tables(v, ds.dt, substeps)
            q, qd = simulate_1dof(np.ascontiguousarray(u), ds.dt, substeps, v, pg,
                                  self.input_hold == 'foh')
            y = qd if self.output == 'velocity' else self.output_gain * q
            outputs = {self.primary: y}
            regress = {'velocity': qd, 'position': q, 'acceleration': np.gradient(qd, ds.dt),
                       'input': ds.inputs['u']}
        return Prediction(outputs, regress)

    def substeps_for(self, v: np.ndarray, dt: float) -> int:
        """The YAML's `substeps`, or `auto_substeps` from the poles of v."""
        return auto_substeps(v, dt) if self.substeps == 'auto' else int(self.substeps)

    def _travel(self, datasets) -> float:
        """Span of q [unit] over the recordings (measured where q is the output)."""
        span = 0.0
        for d in datasets:
            if self.evaluation == 'inverse_dynamics':
                span = max(span, float(np.ptp(d.inputs['q'])))
            elif self.output == 'position':
                span = max(span, float(np.ptp(d.measured[self.primary])) / abs(self.output_gain))
            else:
                span = max(span, float(np.ptp(np.cumsum(d.measured[self.primary]) * d.dt)))
        return max(span, 1e-12)

    def _scales(self, datasets):
        qd = max(float(np.max(np.abs(self.predict(d, self.nominal, {}).regressors['velocity'])))
                 if self.evaluation == 'simulation' else
                 float(np.max(np.abs(d.inputs['q_dot']))) for d in datasets)
        if self.evaluation == 'simulation':
            # the measured velocity is a better scale than a possibly wrong nominal prediction
            meas = [d.measured[self.primary] for d in datasets]
            if self.output == 'velocity':
                qd = max(float(np.max(np.abs(y))) for y in meas)
        force = max(float(np.max(np.abs(self.nominal['gain'] * d.inputs['u']))) for d in datasets)
        umax = max(float(np.max(np.abs(d.inputs['u']))) for d in datasets)
        return max(qd, 1e-9), max(force, 1e-12), max(umax, 1e-12)

    def parameter_specs(self, mechanism, datasets):
        vmax, fmax, umax = self._scales(datasets)
        nom = self.nominal
        inf = float('inf')
        span = self._travel(datasets)
        dt = min(d.dt for d in datasets)
        # the explicit substep must resolve the bristle (or tanh) pole with MAX_SUBSTEPS
        fast = KAPPA * MAX_SUBSTEPS / dt
        s0_low, s0_high = 1e-3 * fmax / span, min(nom['mass'] * fast ** 2, 1e6 * fmax / span)
        vr_low = max(1e-4 * vmax, fmax / (nom['mass'] * fast))
        table = {
            'coulomb_friction': [ParameterSpec('coefficient', 'N', -(nom.get('coulomb') or 0.0),
                                               2.0 * fmax, 0.01 * fmax)],
            'stribeck_friction': [ParameterSpec('f_s', 'N', 0.0, 2.0 * fmax, 0.01 * fmax),
                                  ParameterSpec('v_s', 'unit/s', 1e-4 * vmax, vmax, 0.05 * vmax)],
            'presliding_friction': [ParameterSpec('stiffness', 'N/unit', s0_low, s0_high,
                                                  0.05 * fmax / span, 'upper'),
                                    ParameterSpec('damping', 'N s/unit', 0.0,
                                                  10.0 * np.sqrt(s0_high * nom['mass']),
                                                  0.01 * fmax / vmax, 'upper')],
            'regularised_friction': [ParameterSpec('speed', 'unit/s', vr_low, vmax,
                                                   0.05 * vmax, 'lower')],
            'viscous_friction': [ParameterSpec('coefficient', 'N s/unit',
                                               -(nom.get('viscous') or 0.0), inf,
                                               0.01 * fmax / vmax)],
            'quadratic_friction': [ParameterSpec('coefficient', 'N s^2/unit^2', 0.0, inf,
                                                 0.01 * fmax / vmax ** 2)],
            'stiffness_hardening': [ParameterSpec('k3', 'N/unit^3', 0.0, inf, 1.0)],
            'time_delay': [ParameterSpec('delay', 's', 0.0, 0.2, 1e-3)],
            'input_saturation': [ParameterSpec('u_max', 'unit of u', 0.05 * umax, 1.01 * umax,
                                               0.1 * umax)],
            'offset': [ParameterSpec('value', 'N', -fmax, fmax, 0.01 * fmax)],
        }
        return table[mechanism]

    def initial_guesses(self, mechanism, datasets):
        vmax, fmax, umax = self._scales(datasets)
        span = self._travel(datasets)
        level = (self.nominal.get('coulomb') or 0.0) or 0.05 * fmax
        return {
            'coulomb_friction': [{'coefficient': 0.05 * fmax}, {'coefficient': 0.3 * fmax}],
            'stribeck_friction': [{'f_s': 0.05 * fmax, 'v_s': f * vmax} for f in (0.01, 0.1)],
            # presliding displacement F_c/σ0 from a thousandth to a tenth of the travel
            'presliding_friction': [{'stiffness': level / (f * span), 'damping': 0.0}
                                    for f in (1e-3, 1e-2, 1e-1)],
            'regularised_friction': [{'speed': f * vmax} for f in (1e-3, 1e-2, 1e-1)],
            'viscous_friction': [{'coefficient': 0.1 * fmax / vmax},
                                 {'coefficient': 0.5 * fmax / vmax}],
            'quadratic_friction': [{'coefficient': 0.1 * fmax / vmax ** 2}],
            'stiffness_hardening': [{'k3': 0.0}],
            'time_delay': [{'delay': d} for d in (0.001, 0.005, 0.02)],
            'input_saturation': [{'u_max': f * umax} for f in (0.97, 0.9, 0.75)],
            'offset': [{'value': 0.0}],
        }[mechanism]

    def nominal_terms(self):
        kinds = {'coulomb': 'coulomb_friction', 'viscous': 'viscous_friction',
                 'offset': 'offset', 'stiffness': 'stiffness'}
        return tuple(v for k, v in kinds.items() if self.nominal.get(k))

    def calibration_specs(self):
        specs = []
        for n in self.calibrate:
            value = self.nominal[n]
            lower = -float('inf') if n in ('offset', 'gain') else (1e-12 if n == 'mass' else 0.0)
            specs.append(ParameterSpec(n, '', lower, float('inf'), max(abs(value), 1e-9)))
        return specs


FAMILY = Mechanical1DofFamily
