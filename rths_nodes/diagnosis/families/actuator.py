"""The `actuator` family: Eq. 3 (τ_in → f_out, with θ and z when recorded) plus mechanisms.

The nominal plant is `rths_nodes.motor_model` (exact ZOH of the linear part, set-valued
Coulomb friction); the mechanisms and their simulation live in
`rths_nodes.actuator_mechanisms`, shared with the `actuator` node, so an improved model
written here runs unchanged in the virtual rig:

    coulomb_friction    Δτ_c [N m] added to the friction level (total ≥ 0)
    stribeck_friction   τ_s [N m], v_s [rad/s]: level += τ_s·exp(−(θ̇/v_s)²)
    presliding_friction σ0 [N m/rad], σ1 [N m s/rad]: LuGre bristle in place of level·sgn θ̇
                        (Dahl when σ1 = 0): F = σ0·z + σ1·ż, ż = θ̇ − σ0·|θ̇|/level·z
    regularised_friction ω_r [rad/s]: level·tanh(θ̇/ω_r) in place of level·sgn θ̇
    quadratic_friction  c_q [N m s²/rad²]: level += c_q·θ̇² (opposes motion, like Coulomb)
    viscous_friction    Δb [N m s/rad] added to b (total ≥ 0), exact in the ZOH
    cable_damping       c [N s/m]: f_line = k·e + c·ė, e = z + r·θ; r²c enters the ZOH
    cable_viscoelastic  k_2 [N/m], τ_v [s]: Maxwell arm k_2·(e − e_v), ė_v = (e − e_v)/τ_v
    slack               δ [m]: tension-only line, f_line = 0 while e ≤ δ or while its damping
                        would push (a second ZOH, k = 0)
    stiffness_hardening k_3 [N/m³]: f_line += k_3·e³
    time_delay          d [s]: τ_in(t − d), linear interpolation
    input_saturation    τ_max [N m]: τ_in clipped at ±τ_max
    offset              f_0 [N]: load-cell zero, f_out += f_0

Substeps per sample (`substeps: auto`, the default under `diagnosis`): the linear part is
exact in the ZOH, so four substeps resolve the set-valued law's stick instants; a bench
carriage moves on within each sample (z and ż interpolated to each substep's midpoint); a
speed-dependent friction law held over a substep adds its rate (the bristle or tanh poles,
a Stribeck drop's steepest slope: `actuator_mechanisms.substeps_from_rate`), and a moving
carriage, held at each substep's midpoint, the taut line's fastest pole (strong cable
damping makes it fast): `auto_substeps`.

Backlash is not represented: with the line in pretension the drum is always pulled against one
side of any play, so the bench cannot reveal it (`can_reveal`).

Model YAML (ROS 2 parameter-file form, as config/actuator.yaml)::

    actuator:
      ros__parameters:
        motor: {inertia, viscous_damping, coulomb_friction, cable_stiffness,
                motor_stiffness, pulley_radius}          # Table 1 keys and units
        mechanisms:                                      # optional; written by `rths diagnose`
          cable_damping: {coefficient: 850.0}            # c [N s/m]
          coulomb_friction: {delta_tau_c: 0.1}           # Δτ_c [N m]
          stribeck_friction: {tau_s: 0.2, v_s: 0.01}     # [N m], [rad/s]
          presliding_friction: {stiffness: 4000.0, damping: 0.0}   # [N m/rad], [N m s/rad]
          regularised_friction: {speed: 0.01}            # ω_r [rad/s]
          viscous_friction: {delta_b: 2.0}               # Δb [N m s/rad]
          quadratic_friction: {coefficient: 5.0}         # c_q [N m s²/rad²]
          cable_viscoelastic: {k2: 1.0e5, tau_v: 0.1}    # [N/m], [s]
          slack: {length: 0.001}                         # δ [m]
          stiffness_hardening: {k3: 1.0e10}              # [N/m³]
          time_delay: {delay: 0.004}                     # [s]
          input_saturation: {tau_max: 27.0}              # [N m]
          offset: {f0: 1.5}                              # [N]
        diagnosis: {calibrate: [viscous_damping]}        # optional: nominal keys to re-fit

Outputs compared: f_out [N] (primary) and θ [rad] when recorded.
"""
from __future__ import annotations

import logging

import numpy as np
from scipy.signal import lfilter, savgol_filter

from rths_nodes.bench_io import read_bench_recording
from rths_nodes.diagnosis.families import Dataset, ModelFamily, Prediction
from rths_nodes.diagnosis.locate import detect_period, quantisation_step, repeating_part
from rths_nodes.diagnosis.mechanisms import ParameterSpec
from rths_nodes.actuator_mechanisms import (CARRIAGE_KAPPA, KAPPA, MAX_SUBSTEPS, PARAMS,
                                            SLOT, STRIBECK_KAPPA, mechanism_vector,
                                            smooth_friction_rate, stribeck_rate,
                                            substeps_from_rate, taut_line_rate)
from rths_nodes.actuator_mechanisms import simulate as simulate_augmented
from rths_nodes.motor_model import MotorCableParams

logger = logging.getLogger(__name__)

MOTOR_KEYS = ('inertia', 'viscous_damping', 'coulomb_friction', 'cable_stiffness',
              'motor_stiffness', 'pulley_radius')
# Savitzky–Golay windows (cubic) tried for smoothing and differentiating z [samples], and how
# near the shortest's residual RMS the longest kept must stay (`carriage_track`)
Z_WINDOWS = (41, 81, 161, 321, 641)
Z_SPREAD = 1.05
# terms that change the cable's stiffness at the operating point (screened with k_cable)
STIFFNESS_TERMS = ('slack', 'stiffness_hardening', 'cable_viscoelastic')
EVENT_SUBSTEPS = 4  # substeps per sample with the set-valued law (stick instants, carriage)
# smallest presliding angle τ_c/σ0 fitted [rad]: the load cell then moves by k·r·1e-5 ≈ 0.4 N
# while presliding, the bench's noise
PRESLIDING_MIN_ANGLE = 1e-5

START_WINDOWS = (21, 41, 81, 161, 321, 641)   # [samples] line fits to the record's start
START_SPREAD = 1.3      # a longer line is kept while its residual stays this near the first's
# a quantised start that even a parabola over START_WINDOWS[0] samples leaves this many
# quantisation errors (step/√12) off is a kink (a drum sliding into a stick), and the line
# is fitted over the first KINKED_WINDOWS only
START_KINK = 4.0
KINKED_WINDOWS = (5, 11)
ARM_WINDOW = 2000   # most samples of the load cell that place a Maxwell arm's start


def auto_substeps(p: np.ndarray, m: np.ndarray, dt: float, z_dot: np.ndarray,
                  moving: bool) -> int:
    """Substeps per sample interval dt [s] for motor parameters p and mechanisms m:
    EVENT_SUBSTEPS for the set-valued law's stick instants, more for a smooth friction law
    (its rate at the largest drum speed expected: the drum follows the carriage,
    |θ̇| ≲ max|ż|/r, plus the fixed carriage's creep), for a Stribeck drop
    (`actuator_mechanisms.STRIBECK_KAPPA`) and, on a moving carriage, for the taut line's
    fastest pole (`actuator_mechanisms.CARRIAGE_KAPPA`)."""
    speed = float(np.max(np.abs(z_dot))) / p[5] + 0.01
    n = max(substeps_from_rate(smooth_friction_rate(p, m, speed), dt, EVENT_SUBSTEPS),
            substeps_from_rate(stribeck_rate(p, m), dt, EVENT_SUBSTEPS, STRIBECK_KAPPA))
    if moving:
        n = max(n, substeps_from_rate(taut_line_rate(p, m), dt, EVENT_SUBSTEPS,
                                      CARRIAGE_KAPPA))
    return n


def carriage_track(z: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, int]:
    """The carriage position z [m] and velocity ż [m/s] a bench recording implies, by cubic
    Savitzky–Golay fits.  ż over the longest of Z_WINDOWS whose position residual RMS stays
    within Z_SPREAD of the shortest window's (the position noise), so that ż is as little
    noisy as the carriage's motion allows: a strongly damped line turns ż's noise into force
    (c·ż).  On the independent cable damping + slack pair (c = 20 kN s/m) ż from 41 samples
    is off by 6.7e-5 m/s RMS and the plant's own parameters leave 1.036× the load cell's
    noise; from 161, 8e-6 m/s and 0.990×.  z over the shortest window: the drum follows
    the carriage (θ ≈ −z/r), and a longer window turns z's noise into a slow wander that a
    fit buys back with the inertia (an independent null then went `unexplained`, inertia
    +31 %).  Also returns ż's window [samples]."""
    best = None
    first = None
    for w in Z_WINDOWS:
        if w > z.size:
            break
        smooth = savgol_filter(z, w, 3, mode='interp')
        spread = float(np.sqrt(np.mean((z - smooth) ** 2)))
        if first is None:
            first, position = spread, smooth
        elif spread > Z_SPREAD * first:
            break
        best = w
    return position, savgol_filter(z, best, 3, deriv=1, delta=dt, mode='interp'), best


def start_line(theta: np.ndarray, dt: float, step: float = 0.0
               ) -> tuple[float, float, int, float]:
    """θ [rad] and θ̇ [rad/s] at the record's first sample: a straight line through its start,
    over the longest of START_WINDOWS whose residual RMS is within START_SPREAD of the
    21-sample line's (the noise): a plant at rest (sticking, or before the excitation) is
    placed to the mean of many samples, not of 21.  A start error that friction holds on to
    never decays (a sticking plant has a continuum of rest positions), and 21 samples of
    2 µrad noise leave ±0.9 µrad, which a fit then buys back with a term of the library.
    A record of an encoder of `step` [rad] that starts with a kink (`kinked_start`) gets a
    line over KINKED_WINDOWS instead: on the independent plant's strong Stribeck step, seed
    3, the drum slides for 9 samples and sticks, an 81-sample line put θ(0) 93 µrad off, and
    the plant's own model stuck 18 µrad away from it for 2.4 s (θ 15× its floor there).
    Also returns the samples the line spans and its residual RMS [rad]."""
    best, first, samples, spread = None, None, 1, 0.0
    windows = KINKED_WINDOWS if kinked_start(theta, step) else START_WINDOWS
    for w in windows:
        if w > theta.size:
            break
        t = np.arange(w) * dt
        coef = np.polyfit(t, theta[:w], 1)
        rms = float(np.sqrt(np.mean((theta[:w] - np.polyval(coef, t)) ** 2)))
        if first is None:
            first = rms
        elif rms > START_SPREAD * first:
            break
        best, samples, spread = coef, w, rms
    if best is None:
        return float(theta[0]), 0.0, 1, 0.0
    return float(best[1]), float(best[0]), samples, spread


_STARTS: dict = {}     # start_line of a record's first samples (they never change in a fit)


def record_start(theta: np.ndarray, dt: float, step: float) -> tuple[float, float, int, float]:
    """`start_line`, computed once per record: it reads only the first max(START_WINDOWS)
    samples of the measured θ, and a diagnosis simulates each record thousands of times
    (≈ 5 % of the strong Stribeck step's diagnosis went into placing the same start again)."""
    key = (theta[:max(START_WINDOWS)].tobytes(), dt, step)
    start = _STARTS.get(key)         # (the diagnosis simulates its records in threads)
    if start is None:
        if len(_STARTS) > 256:
            _STARTS.clear()
        start = _STARTS[key] = start_line(theta, dt, step)
    return start


def kinked_start(theta: np.ndarray, step: float) -> bool:
    """True when a quantised θ record (`step` [rad] > 0) does not start smoothly: a parabola
    over its first START_WINDOWS[0] samples leaves a residual (its degrees of freedom
    restored) above START_KINK quantisation errors.  A plant at rest, creeping or following
    a carriage starts smoothly; one that slides into a stick within those samples does not."""
    w = START_WINDOWS[0]
    if step <= 0.0 or theta.size < w:
        return False
    t = np.arange(w, dtype=float)
    rest = theta[:w] - np.polyval(np.polyfit(t, theta[:w], 2), t)
    return bool(np.sqrt(rest @ rest / (w - 3)) > START_KINK * step / np.sqrt(12.0))


def load_cell_start(f_out: np.ndarray, simulate_start, theta0: float, variance: float,
                    step: float) -> float:
    """θ(0) [rad] placed by the load cell as well as by the encoder.  An encoder places a
    plant at rest only within one count (`step` [rad], 6 µrad for 2²⁰ counts), and friction
    keeps that error: k·r·6 µrad is 0.2 N of f_out for the whole record, which a fit buys back
    with an `offset`.  The load cell's first samples see the start too: one Gauss–Newton
    step on them, f(θ0 + δ) ≈ f(θ0) + s·δ with s from simulate_start (θ0 ↦ f_out over those
    samples, the model as it stands), and δ weighted against the encoder's `variance`
    [rad²] by its own, then kept within half a count when θ is quantised."""
    f0 = simulate_start(theta0)
    h = max(step, np.sqrt(variance), 1e-9)
    with np.errstate(invalid='ignore', over='ignore'):   # a fit's trial may diverge
        s = (simulate_start(theta0 + h) - f0) / h
        gain = float(s @ s)
    if not np.isfinite(gain) or gain <= 0.0 or s.size < 3:
        return theta0
    r = f_out[:s.size] - f0
    delta = float(s @ r) / gain
    rest = r - s * delta
    variance_f = float(rest @ rest) / (s.size - 1) / gain
    delta *= variance / (variance + variance_f)
    if step > 0:
        delta = float(np.clip(delta, -0.5 * step, 0.5 * step))
    return theta0 + delta


def settled_period(tau_in: np.ndarray, z: np.ndarray, moving: bool) -> int:
    """Samples per period of an excitation (and of a moving carriage) that repeats from the
    record's first sample, 0 when it does not: a bench recorded once its periodic response
    has settled (the independent plant runs one whole period before it records) starts in
    the state that each period ends in.  A record that starts with its ramp-in or at rest
    repeats only later, and its start is not a period's."""
    periodic = detect_period(tau_in)
    if moving:
        periodic = repeating_part(periodic, [z])
    return periodic.length if periodic is not None and periodic.start == 0 else 0


def delay_history(tau_in: np.ndarray, delay: float, dt: float, period: int
                  ) -> tuple[np.ndarray, int]:
    """The torque record with what a delay of `delay` [s] reaches back to before its first
    sample, and how many samples that is: a record in periodic steady state with `period`
    samples (`settled_period`) was driven before it began by its period's end; another
    record gets nothing (`simulate` holds its first sample there).  Holding the first sample
    instead, the independent plant's 10 ms delay on a settled multisine to 15 Hz left the
    plant's own parameters 8.9× θ's residual elsewhere (RMS) over the first 25 samples (1.04×
    with the period's end), and the fit bent b and I by 5 and 9 % to buy part of it back."""
    if delay <= 0.0 or not 0 < period <= tau_in.size:    # (a slice shorter than a period)
        return tau_in, 0
    lead = min(int(np.ceil(delay / dt)) + 1, period)
    return np.concatenate((tau_in[period - lead:period], tau_in)), lead


def settled_arm_stretch(stretch: np.ndarray, dt: float, tau_v: float, length: int) -> float:
    """The Maxwell arm's stretch a = e − e_v [m] at the first sample of a record in periodic
    steady state with period `length` samples, from the line stretch e [m] it measures.
    Over one period ȧ = ė − a/τ_v takes a(0) to a(0)·ρ^L + A (ρ = exp(−dt/τ_v); A the arm's
    stretch from rest, e linear over each sample as `maxwell_relax` takes it), and a settled
    record ends its period where it began: a(0) = A/(1 − ρ^L).  Started relaxed (a = 0)
    instead, the independent plant's strong Maxwell arm (k₂ 80 kN/m, τ_v 0.5 s, seed 2)
    leaves the plant's own model 10× θ's floor over the first 0.25 s and 2.4× over the
    estimation data."""
    rho = float(np.exp(-dt / tau_v))
    rise = np.diff(np.append(stretch[:length], stretch[0]))      # the period closes on e(0)
    a = lfilter([(1.0 - rho) * tau_v / dt], [1.0, -rho], rise)[-1]
    return float(a / (1.0 - rho ** length))


def arm_start(f_out: np.ndarray, simulate_window, settled: float) -> float:
    """The Maxwell arm's stretch [m] at the record's first sample, between relaxed (0: a bench
    that starts at rest, as `rths sysid bench` records its multisine from the first sample)
    and `settled` (where a settled period ends, `settled_arm_stretch`): a = w·settled, w in
    [0, 1] fitted by least squares to the load cell's first samples, simulate_window(a) ↦
    f_out over them.  The input alone cannot tell the two starts apart (both repeat from the
    first sample); the arm's force k₂·a, decaying over τ_v, can (the independent plant's
    strong arm, seed 2: k₂·a(0) ≈ 1 N against 0.5 N of noise)."""
    relaxed = simulate_window(0.0)
    with np.errstate(invalid='ignore', over='ignore'):   # a fit's trial may diverge
        s = simulate_window(settled) - relaxed
        gain = float(s @ s)
    if not np.isfinite(gain) or gain <= 0.0:
        return 0.0
    w = float(s @ (f_out[:s.size] - relaxed)) / gain
    return float(np.clip(w, 0.0, 1.0)) * settled


class ActuatorFamily(ModelFamily):
    """Eq. 3 actuator on the bench: τ_in [N m] (and z [m]) in, f_out [N] (and θ [rad]) out."""

    name = 'actuator'
    primary = 'f_out'
    units = {'f_out': 'N', 'theta': 'rad'}
    supported = tuple(PARAMS)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        MotorCableParams(**self.nominal)   # validates the nominal
        substeps = self.settings.get('substeps', 'auto')
        if substeps != 'auto' and not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f'{self.source}: diagnosis.substeps must be auto or an integer '
                             f'>= 1, got {substeps!r}')
        self.substeps = substeps

    @classmethod
    def from_document(cls, doc: dict, source: str) -> 'ActuatorFamily':
        try:
            params = doc['actuator']['ros__parameters']
            motor = params['motor']
        except (KeyError, TypeError):
            raise ValueError(f'{source}: an actuator model needs actuator: ros__parameters: '
                             'motor: {...}') from None
        unknown = set(params) - {'motor', 'mechanisms', 'diagnosis'}
        if unknown:
            raise ValueError(f'{source}: unknown key(s) under actuator.ros__parameters: '
                             f'{", ".join(sorted(unknown))}')
        missing = [k for k in MOTOR_KEYS if k not in motor]
        extra = [k for k in motor if k not in MOTOR_KEYS]
        if missing or extra:
            raise ValueError(f'{source}: actuator.ros__parameters.motor: missing '
                             f'{missing or "none"}, unknown {extra or "none"}')
        nominal = {k: float(motor[k]) for k in MOTOR_KEYS}
        mechanisms = params.get('mechanisms') or {}
        mechanism_vector(mechanisms)       # validates names and keys
        diag = params.get('diagnosis') or {}
        return cls(nominal, mechanisms, diag.get('calibrate', []), diag, source)

    def to_document(self, nominal, mechanisms):
        params = {'motor': {k: float(nominal[k]) for k in MOTOR_KEYS}}
        if mechanisms:
            params['mechanisms'] = {m: {k: float(v) for k, v in vals.items()}
                                    for m, vals in mechanisms.items()}
        return {'actuator': {'ros__parameters': params}}

    def load(self, path: str) -> Dataset:
        """A bench recording; one of the rig (its substep torques recorded) is replayed at the
        controller's substep rate with z as the actuator held it, not smoothed."""
        rec = read_bench_recording(path)
        dt = rec.dt
        measured = {'f_out': rec.f_out.copy()}
        if rec.theta is not None:
            measured['theta'] = rec.theta.copy()
        fine = rec.substep_inputs()
        if fine is not None:
            tau_fine, z_fine, z_dot_fine, h = fine
            z = np.zeros_like(rec.t) if rec.z is None else rec.z
            z_dot = np.zeros_like(rec.t) if rec.z_rate is None else rec.z_rate
            inputs = {'tau_in': rec.tau_in.copy(), 'z': np.ascontiguousarray(z, dtype=float),
                      'z_dot': np.ascontiguousarray(z_dot, dtype=float),
                      'tau_fine': np.ascontiguousarray(tau_fine),
                      'z_fine': np.ascontiguousarray(z_fine),
                      'z_dot_fine': np.ascontiguousarray(z_dot_fine)}
            info = {'moving_carriage': bool(np.ptp(z) > 1e-4),
                    'theta_recorded': rec.theta is not None,
                    'substeps_recorded': rec.tau_sub.shape[1], 'substep_dt': h}
            inputs['theta_dot'] = rec.theta_dot.copy()       # the recorded motor speed
            return Dataset(str(path), rec.t.copy(), dt, measured, inputs, info)
        if rec.z is not None and len(rec.z) > Z_WINDOWS[0]:
            z, z_dot, _ = carriage_track(rec.z, dt)
        else:
            z = np.zeros_like(rec.t)
            z_dot = np.zeros_like(rec.t)
        inputs = {'tau_in': rec.tau_in.copy(), 'z': np.ascontiguousarray(z),
                  'z_dot': np.ascontiguousarray(z_dot)}
        moving = bool(rec.z is not None and np.ptp(rec.z) > 1e-4)
        info = {'moving_carriage': moving,
                'theta_recorded': rec.theta is not None,
                'theta_step': quantisation_step(rec.theta) if rec.theta is not None else 0.0,
                'settled_period': settled_period(inputs['tau_in'], inputs['z'], moving)}
        return Dataset(str(path), rec.t.copy(), dt, measured, inputs, info)

    def regime_not_entered(self, mechanism, datasets, nominal, mechanisms):
        """A slack line that never goes slack over `datasets` (its predicted force stays
        above zero: the term then acts as a longer line, its zero moved by δ, which a stiffer
        line with a shifted zero, a hardening, does as well), or an input never clipped.
        A rig recording (its load cell read at the step's end) is not judged."""
        if any('tau_fine' in ds.inputs for ds in datasets):
            return None
        if mechanism == 'slack':
            zero = mechanisms.get('offset', {}).get('f0', 0.0)
            lowest = min(float(np.min(self.predict(ds, nominal, mechanisms).outputs['f_out']))
                         for ds in datasets) - zero
            if lowest > 0.0:
                length = mechanisms['slack']['length']
                return (f'the line never goes slack in these records (its force stays at '
                        f'{lowest:.4g} N or more): the term acts here as a line '
                        f'{length * 1e3:.3g} mm longer, not as slack')
        if mechanism == 'input_saturation':
            limit = mechanisms['input_saturation']['tau_max']
            peak = max(float(np.max(np.abs(ds.inputs['tau_in']))) for ds in datasets)
            if peak <= limit:
                return (f'the input never reaches the clip (|τ_in| ≤ {peak:.4g} N m, '
                        f'τ_max = {limit:.4g} N m): the term changes nothing here')
        return None

    def simulate(self, ds: Dataset, nominal, mechanisms) -> Prediction:
        params = MotorCableParams(**{k: nominal[k] for k in MOTOR_KEYS})
        tau = np.ascontiguousarray(ds.inputs['tau_in'])
        z = ds.inputs['z']
        p, m = params.as_array(), mechanism_vector(mechanisms)
        substeps = self.substeps
        if substeps == 'auto':
            substeps = auto_substeps(p, m, ds.dt, ds.inputs['z_dot'],
                                     bool(ds.info.get('moving_carriage')))
        theta_dot0, arm0 = 0.0, 0.0
        tau_led, lead = delay_history(tau, m[SLOT['time_delay', 'delay']], ds.dt,
                                      ds.info.get('settled_period', 0))
        if 'tau_fine' in ds.inputs and 'theta' in ds.measured:   # the rig's recorded state
            theta0 = float(ds.measured['theta'][0])
            theta_dot0 = float(ds.inputs['theta_dot'][0])
        elif 'theta' in ds.measured:     # start where the encoder and the load cell say
            step = ds.info.get('theta_step', 0.0)
            theta0, theta_dot0, samples, spread = record_start(ds.measured['theta'], ds.dt,
                                                               step)
            length = ds.info.get('settled_period', 0)
            tau_v = m[SLOT['cable_viscoelastic', 'tau_v']]
            if m[SLOT['cable_viscoelastic', 'k2']] > 0.0 and 0 < length <= len(ds):
                window = slice(0, min(len(ds), ARM_WINDOW,
                                      max(START_WINDOWS[-1], int(3.0 * tau_v / ds.dt))))

                def simulate_window(a):
                    return simulate_augmented(tau_led[:lead + window.stop], z[window],
                                              ds.inputs['z_dot'][window], ds.dt, substeps, p,
                                              m, theta0, theta_dot0, True, a, lead)[2]
                arm0 = arm_start(ds.measured['f_out'], simulate_window, settled_arm_stretch(
                    z + params.pulley_radius * ds.measured['theta'], ds.dt, tau_v, length))
            start = slice(0, samples)

            def simulate_start(th0):
                return simulate_augmented(tau_led[:lead + samples], z[start],
                                          ds.inputs['z_dot'][start], ds.dt, substeps, p, m,
                                          th0, theta_dot0, True, arm0, lead)[2]
            theta0 = load_cell_start(ds.measured['f_out'], simulate_start, theta0,
                                     spread ** 2 / samples + step ** 2 / 12.0, step)
        else:
            theta0 = params.equilibrium_angle(float(ds.measured['f_out'][0]), float(z[0]))
        if 'tau_fine' in ds.inputs:       # a rig recording: one plant substep per controller
            every = ds.info['substeps_recorded']          # substep, as the actuator ran it
            theta, theta_dot, f_out, stretch = (
                a[::every] for a in simulate_augmented(
                    ds.inputs['tau_fine'], ds.inputs['z_fine'], ds.inputs['z_dot_fine'],
                    ds.info['substep_dt'], 1, p, m, float(theta0), theta_dot0))
            # the load cell reads at the step's end, with z there, not with the z held over
            # the next step's first substep: the line's elastic force at the recorded z
            # (exact for Eq. 3; rate-dependent mechanisms keep the held rate)
            held = ds.inputs['z_fine'][::every]
            f_out = f_out + params.cable_stiffness * (z - held)
            stretch = stretch + (z - held)
        else:
            theta, theta_dot, f_out, stretch = simulate_augmented(
                tau_led, z, ds.inputs['z_dot'], ds.dt, substeps, p, m, float(theta0),
                theta_dot0, True, arm0, lead)
        outputs = {'f_out': f_out}
        if 'theta' in ds.measured:
            outputs['theta'] = theta
        accel = np.gradient(theta_dot, ds.dt)
        regressors = {'velocity [rad/s]': theta_dot, 'force [N]': f_out,
                      'position [rad]': theta, 'acceleration [rad/s^2]': accel,
                      'line stretch rate [m/s]': ds.inputs['z_dot'] + params.pulley_radius *
                      theta_dot, 'input [N m]': tau}
        return Prediction(outputs, regressors)

    def calibration_specs(self):
        specs = []
        for n in self.calibrate:
            lower = 1e-9 if n in ('inertia', 'cable_stiffness', 'pulley_radius') else 0.0
            scale = max(abs(self.nominal[n]), 1e-3)
            specs.append(ParameterSpec(n, '', lower, float('inf'), scale))
        return specs

    def parameter_specs(self, mechanism, datasets):
        nom = self.nominal
        tau_peak = max(float(np.max(np.abs(d.inputs['tau_in']))) for d in datasets)
        k = nom['cable_stiffness']
        # the held bristle (or tanh) pole must be resolved with MAX_SUBSTEPS substeps; a
        # presliding angle τ_c/σ0 below PRESLIDING_MIN_ANGLE cannot be told from the
        # set-valued law on the bench, and would only cost substeps
        fast = KAPPA * MAX_SUBSTEPS / min(d.dt for d in datasets)
        r = nom['pulley_radius']
        level = max(nom['coulomb_friction'], 0.1)
        s0_high = max(nom['inertia'] * fast ** 2 - r * r * k - r * nom['motor_stiffness'], 20.0)
        s0_high = min(s0_high, level / PRESLIDING_MIN_ANGLE)
        s1_high = np.sqrt(s0_high * nom['inertia'])     # a critically damped bristle
        vr_low = level / (nom['inertia'] * fast)   # the tanh slope the substeps resolve
        table = {
            'coulomb_friction': [ParameterSpec('delta_tau_c', 'N m', -nom['coulomb_friction'],
                                               10.0, 0.1)],
            'stribeck_friction': [ParameterSpec('tau_s', 'N m', 0.0, 10.0, 0.1),
                                  ParameterSpec('v_s', 'rad/s', 1e-4, 1.0, 0.01)],
            'presliding_friction': [ParameterSpec('stiffness', 'N m/rad', 10.0, s0_high, 1e3,
                                                  'upper'),
                                    ParameterSpec('damping', 'N m s/rad', 0.0, s1_high, 1.0,
                                                  'upper')],
            'regularised_friction': [ParameterSpec('speed', 'rad/s', vr_low, 1.0, 0.01,
                                                   'lower')],
            'viscous_friction': [ParameterSpec('delta_b', 'N m s/rad', -nom['viscous_damping'],
                                               1e3, 1.0)],
            'quadratic_friction': [ParameterSpec('coefficient', 'N m s^2/rad^2', 0.0, 1e4, 1.0)],
            'cable_damping': [ParameterSpec('coefficient', 'N s/m', 0.0, 100.0 * k, 1e3)],
            'cable_viscoelastic': [ParameterSpec('k2', 'N/m', 0.0, 10.0 * k, 0.1 * k),
                                   ParameterSpec('tau_v', 's', 1e-3, 100.0, 0.1)],
            'slack': [ParameterSpec('length', 'm', 0.0, 0.05, 1e-3)],
            'stiffness_hardening': [ParameterSpec('k3', 'N/m^3', 0.0, 1e16, 1e10)],
            'time_delay': [ParameterSpec('delay', 's', 0.0, 0.1, 1e-3)],
            'input_saturation': [ParameterSpec('tau_max', 'N m', 0.05 * tau_peak,
                                               1.01 * tau_peak, 0.1 * tau_peak)],
            'offset': [ParameterSpec('f0', 'N', -1e3, 1e3, 1.0)],
        }
        return table[mechanism]

    def initial_guesses(self, mechanism, datasets):
        tau_peak = max(float(np.max(np.abs(d.inputs['tau_in']))) for d in datasets)
        k = self.nominal['cable_stiffness']
        level = max(self.nominal['coulomb_friction'], 0.1)
        guesses = {
            'coulomb_friction': [{'delta_tau_c': 0.05}, {'delta_tau_c': -0.05}],
            # a grid: the cost has local minima along v_s (few samples carry it), and one
            # evaluation costs milliseconds
            'stribeck_friction': [{'tau_s': ts, 'v_s': float(v)}
                                  for ts in (0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0)
                                  for v in np.logspace(-3.3, -0.7, 14)],
            # presliding angle τ_c/σ0 of 20 µrad to 1 mrad (the fixed carriage moves ~0.4 mrad)
            'presliding_friction': [{'stiffness': level / a, 'damping': 0.0}
                                    for a in (2e-5, 1e-4, 1e-3)],
            'regularised_friction': [{'speed': w} for w in (5e-3, 2e-2, 1e-1)],
            'viscous_friction': [{'delta_b': 1.0}, {'delta_b': -1.0}],
            'quadratic_friction': [{'coefficient': 1.0}],
            'cable_damping': [{'coefficient': c} for c in (1e3, 3e4)],
            'cable_viscoelastic': [{'k2': 0.2 * k, 'tau_v': tv} for tv in (0.03, 0.3, 3.0)],
            'slack': [{'length': d} for d in (1e-4, 1e-3, 5e-3)],
            'stiffness_hardening': [{'k3': 1e9}, {'k3': 1e11}],
            'time_delay': [{'delay': d} for d in (0.001, 0.005, 0.02)],
            # the cost is flat while τ_max is above the peak: start just below it too
            'input_saturation': [{'tau_max': f * tau_peak}
                                 for f in (0.9995, 0.999, 0.997, 0.99, 0.97, 0.9, 0.75)],
            'offset': [{'f0': 0.0}],
        }
        return guesses[mechanism]

    def screen_partners(self, mechanism):
        return ('cable_stiffness',) if mechanism in STIFFNESS_TERMS else ()

    def nominal_terms(self):
        terms = ['viscous_friction', 'offset']
        if self.nominal['coulomb_friction'] > 0:
            terms.append('coulomb_friction')
        return tuple(terms)

    def can_reveal(self, mechanism, datasets):
        if mechanism not in self.supported:
            return False, ('with the line in pretension the drum is always pulled against one '
                           'side of any play; the actuator bench cannot reveal backlash')
        return True, ''


FAMILY = ActuatorFamily
