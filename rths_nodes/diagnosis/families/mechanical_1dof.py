"""The `mechanical_1dof` family: m·q̈ = g·u − k·q − c·q̇ − F_c·sgn(q̇) − offset + mechanisms.

q [m or rad], u the input [V, N, N m …], g the input gain [N/unit], m the mass [kg or kg m²].
Any nominal term may be absent (null or omitted).  The output is q·output_gain
(`output: position`) or q̇ (`output: velocity`).

Evaluation:
  simulation        open-loop simulation from rest, semi-implicit Euler with set-valued
                    Coulomb friction (stick while the other forces are within ±F_c).
  inverse_dynamics  for closed-loop recordings that cannot be simulated open loop: the measured
                    q is low-pass filtered (zero-phase Butterworth at `derivative_cutoff` [Hz])
                    and differentiated; the model force m·q̈ + … is compared with g·u (+ a
                    recorded external force), both through the same filter.  The residual is
                    in force units.

Mechanisms: coulomb_friction {coefficient [N]}, stribeck_friction {f_s [N], v_s [unit/s]},
viscous_friction {coefficient [N s/unit]}, quadratic_friction {coefficient [N s²/unit²]},
stiffness_hardening {k3 [N/unit³]}, time_delay {delay [s]}, input_saturation {u_max [unit of
u]}, offset {value [N]}.  Coefficients add to the nominal term of the same kind.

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
from scipy.signal import butter, sosfiltfilt

from rths_nodes.diagnosis.families import Dataset, ModelFamily, Prediction
from rths_nodes.diagnosis.mechanisms import ParameterSpec

logger = logging.getLogger(__name__)

TERMS = ('mass', 'gain', 'stiffness', 'viscous', 'coulomb', 'offset')
SETTINGS = ('output', 'output_gain', 'evaluation', 'derivative_cutoff', 'calibrate', 'signals',
            'mechanisms', 'substeps')
PARAMS = {
    'coulomb_friction': ('coefficient',),
    'stribeck_friction': ('f_s', 'v_s'),
    'viscous_friction': ('coefficient',),
    'quadratic_friction': ('coefficient',),
    'stiffness_hardening': ('k3',),
    'time_delay': ('delay',),
    'input_saturation': ('u_max',),
    'offset': ('value',),
}


def _terms(nominal: dict, mechanisms: dict) -> np.ndarray:
    """Kernel vector (m, g, k, c, F_c, offset, F_s, v_s, c_q, k3, u_max)."""
    mech = {(n, k): float(v) for n, d in mechanisms.items() for k, v in d.items()}
    return np.array([
        nominal['mass'], nominal['gain'], nominal.get('stiffness') or 0.0,
        (nominal.get('viscous') or 0.0) + mech.get(('viscous_friction', 'coefficient'), 0.0),
        (nominal.get('coulomb') or 0.0) + mech.get(('coulomb_friction', 'coefficient'), 0.0),
        (nominal.get('offset') or 0.0) + mech.get(('offset', 'value'), 0.0),
        mech.get(('stribeck_friction', 'f_s'), 0.0), mech.get(('stribeck_friction', 'v_s'), 1.0),
        mech.get(('quadratic_friction', 'coefficient'), 0.0),
        mech.get(('stiffness_hardening', 'k3'), 0.0),
        mech.get(('input_saturation', 'u_max'), np.inf)])


def _delayed(u: np.ndarray, delay: float, dt: float) -> np.ndarray:
    """u(t − delay) by linear interpolation, held at u[0] before the start."""
    if delay <= 0.0:
        return u
    idx = np.arange(u.shape[0]) - delay / dt
    return np.interp(idx, np.arange(u.shape[0]), u, left=u[0])


@njit(cache=True)
def simulate_1dof(u, dt, substeps, v):
    """Open-loop simulation from rest.  Returns (q, q̇) at the sample instants."""
    n = u.shape[0]
    m, g, k, c, fc, off, fs, vs, cq, k3, umax = (v[0], v[1], v[2], v[3], v[4], v[5], v[6],
                                                  v[7], v[8], v[9], v[10])
    h = dt / substeps
    q = np.empty(n)
    qd = np.empty(n)
    x, w = 0.0, 0.0
    for i in range(n):
        q[i] = x
        qd[i] = w
        ui = u[i]
        if ui > umax:
            ui = umax
        elif ui < -umax:
            ui = -umax
        for _ in range(substeps):
            other = g * ui - k * x - k3 * x * x * x - off
            level = fc + cq * w * w
            if fs > 0.0:
                level += fs * np.exp(-(w / vs) ** 2)
            if level < 0.0:
                level = 0.0
            if w == 0.0:
                if abs(other) <= level:
                    continue           # stick
                fric = level if other > 0.0 else -level
            else:
                fric = level if w > 0.0 else -level
            w_new = (w + h / m * (other - fric)) / (1.0 + h * c / m)
            moving = w if w != 0.0 else fric
            if w_new * moving < 0.0:
                w_new = 0.0
            x += h * w_new
            w = w_new
    return q, qd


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
        self.substeps = int(s.get('substeps', 4))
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
                    'calibrate'):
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
    def predict(self, ds, nominal, mechanisms):
        v = _terms(nominal, mechanisms)
        delay = float(mechanisms.get('time_delay', {}).get('delay', 0.0))
        u = _delayed(ds.inputs['u'], delay, ds.dt)
        if self.evaluation == 'inverse_dynamics':
            q, qd, qdd = ds.inputs['q'], ds.inputs['q_dot'], ds.inputs['q_ddot']
            m, g, k, c, fc, off, fs, vs, cq, k3, umax = v
            u_eff = np.clip(u, -umax, umax)
            sgn = np.sign(qd)
            friction = (fc + fs * np.exp(-(qd / vs) ** 2)) * sgn + c * qd + cq * qd * np.abs(qd)
            model = m * qdd + k * q + k3 * q ** 3 + friction + off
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
            q, qd = simulate_1dof(np.ascontiguousarray(u), ds.dt, self.substeps, v)
            y = qd if self.output == 'velocity' else self.output_gain * q
            outputs = {self.primary: y}
            regress = {'velocity': qd, 'position': q, 'acceleration': np.gradient(qd, ds.dt),
                       'input': ds.inputs['u']}
        return Prediction(outputs, regress)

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
        table = {
            'coulomb_friction': [ParameterSpec('coefficient', 'N', -(nom.get('coulomb') or 0.0),
                                               2.0 * fmax, 0.01 * fmax)],
            'stribeck_friction': [ParameterSpec('f_s', 'N', 0.0, 2.0 * fmax, 0.01 * fmax),
                                  ParameterSpec('v_s', 'unit/s', 1e-4 * vmax, vmax, 0.05 * vmax)],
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
        return {
            'coulomb_friction': [{'coefficient': 0.05 * fmax}, {'coefficient': 0.3 * fmax}],
            'stribeck_friction': [{'f_s': 0.05 * fmax, 'v_s': f * vmax} for f in (0.01, 0.1)],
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
