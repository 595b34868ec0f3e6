"""Grey-box identification of the Eq. 3 motor/cable model from bench recordings (paper §4).

Procedure (the paper's, as MATLAB's nlgreyest would run it, plus uncertainty):
  1. Grid search: every combination of log-spaced values of the free parameters over a wide
     range around the prior model (default ×/÷ 10, 7 values each); the lowest cost is the
     initial guess.
  2. Local identifiability at that guess (Jacobian): free parameters the data cannot determine
     (relative standard error above `unidentifiable_rse`) are held at their prior value and
     flagged, unless the caller insists on estimating them.
  3. Bounded nonlinear least squares (scipy trust-region reflective) within ±20 % of the current
     estimate, re-centred and repeated until no estimate moves more than `tolerance` and none
     sits on a bound.
  4. Standard errors and correlations from a central-difference Jacobian at the optimum,
     σ² (JᵀJ)⁻¹, also inflated for residual autocorrelation and for a residual that repeats
     with the periods of a periodic excitation (`period_inflation`).
  5. Discretisation: the shift that doubling the plant substeps would make in each estimate,
     linearised at the optimum (−(JᵀJ)⁻¹Jᵀ Δr), in standard errors; above SUBSTEP_SHIFT the
     substeps are doubled and steps 3–5 repeated (up to MAX_SUBSTEPS).  A parameter as weak
     as k_motor beside r²·k_cable moves by many standard errors with the substeps while the
     residual stays at the noise floor: without this its standard error would not cover
     the model's own discretisation error.

Model output.  The load-cell force f_out [N] is always fitted; the encoder angle θ [rad] is
fitted too when every recording has it (with one zero offset per recording, estimated in
closed form: the encoder's zero is arbitrary).  A load-cell zero offset per recording is
estimated the same way (`force_offset`): a parameter whose only effect on f_out is a constant
shift of a few mN (k_motor beside r²·k_cable) is then seen to be undetermined, as it is on any
real bench, where the load cell's zero is not known to a few mN.  Outputs are weighted by the
inverse of their noise level, re-estimated after each round (MATLAB's OutputWeight 'noise').
Each recording is simulated from rest at the static angle of its first samples' mean force;
the first `warmup` seconds are left out of the cost (initial stick state).  The simulation is
`rths_nodes.motor_model.simulate` (numba), the plant the actuator node runs.  A recording of
the rig itself carries the torque of every controller substep (the controller changes it
within a control step, and the state is recorded at the step's end): it is replayed at that
rate, one plant substep per controller substep, z where the actuator held it, exactly as the
actuator ran; other recordings hold each sample's torque over its interval (`substeps`) while
a moving carriage moves on within it (`simulate_recording`).
"""
from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass, field, fields, replace

import numpy as np
from scipy.optimize import least_squares

from rths_nodes.bench_io import BenchRecording
from rths_nodes.motor_model import MotorCableParams, simulate
from rths_nodes.small_linalg import gram_inverse, one_blas_thread
from rths_nodes.sysid.periods import periodic_part
from rths_nodes.sysid.ramp import autocorrelation_inflation

logger = logging.getLogger(__name__)

PARAMETERS = tuple(f.name for f in fields(MotorCableParams))
SYMBOLS = {'inertia': 'I', 'viscous_damping': 'b', 'coulomb_friction': 'tau_c',
           'cable_stiffness': 'k_cable', 'motor_stiffness': 'k_motor', 'pulley_radius': 'r'}
LABELS = {'inertia': 'Total inertia I', 'viscous_damping': 'Viscous damping coefficient b',
          'coulomb_friction': 'Coulomb friction tau_c',
          'cable_stiffness': 'Cable effective stiffness k_cable',
          'motor_stiffness': 'Motor rotational stiffness k_motor',
          'pulley_radius': 'Pulley radius r'}
UNITS = {'inertia': 'kg m^2', 'viscous_damping': 'N m s/rad', 'coulomb_friction': 'N m',
         'cable_stiffness': 'N/m', 'motor_stiffness': 'N/rad', 'pulley_radius': 'm'}
DEFAULT_FREE = ('viscous_damping', 'coulomb_friction', 'cable_stiffness', 'motor_stiffness')


@dataclass
class FitOptions:
    """Settings of the grey-box fit."""

    free: tuple[str, ...] = DEFAULT_FREE   # parameters to estimate (the rest stay fixed)
    substeps: int = 2                # plant substeps per sample in the fit [-]
    warmup: float = 1.0              # seconds at the start of each recording left out [s]
    grid_points: int = 7             # grid values per free parameter [-]
    grid_span: float = 10.0          # grid covers prior/span … prior·span (log-spaced) [-]
    bound_fraction: float = 0.2      # NLS bounds: estimate·(1 ± bound_fraction) [-]
    max_rounds: int = 30             # NLS re-centring rounds [-]: from a grid point at
    #                                  prior/span, ±bound_fraction per round needs
    #                                  ln(10)/ln(1.2) ≈ 13 rounds only to get there
    tolerance: float = 1e-3          # convergence: largest relative change in a round [-]
    unidentifiable_rse: float = 0.1  # relative standard error (corrected) above which a
    #                                  parameter is held at its prior value and flagged [-]
    keep_unidentifiable: bool = False  # estimate them anyway
    use_theta: bool | None = None    # fit θ as a second output (None: if every file has it)
    jacobian_step: float = 1e-3      # relative step of the central-difference Jacobian [-]
    effective_weights: bool = True   # weight outputs by noise variance × autocorrelation
    force_offset: bool = True        # estimate a load-cell zero offset per recording
    progress: bool = True            # tqdm progress bars

    def __post_init__(self):
        unknown = [p for p in self.free if p not in PARAMETERS]
        if unknown:
            raise ValueError(f'unknown parameter(s) to free: {unknown}; choose from '
                             f'{list(PARAMETERS)}')
        if not self.free:
            raise ValueError('no free parameters')
        if not 0.0 < self.bound_fraction < 1.0:
            raise ValueError('bound_fraction must be in (0, 1)')


class Problem:
    """Recordings + fixed parameters → weighted residuals of the free parameters."""

    def __init__(self, recordings: list[BenchRecording], prior: MotorCableParams,
                 options: FitOptions):
        if not recordings:
            raise ValueError('no recordings to fit')
        self.recordings = recordings
        self.prior = prior
        self.options = options
        self.free = tuple(options.free)
        has_theta = all(r.theta is not None for r in recordings)
        self.use_theta = has_theta if options.use_theta is None else options.use_theta
        if self.use_theta and not has_theta:
            missing = [r.path for r in recordings if r.theta is None]
            raise ValueError(f'θ output requested but these recordings have no theta: {missing}')
        self.keep = []
        for r in recordings:
            first = int(np.ceil(options.warmup / r.dt - 1e-9))
            if first >= len(r) - 10:
                raise ValueError(f'{r.path}: {r.duration:.3g} s is too short for a warm-up of '
                                 f'{options.warmup} s')
            self.keep.append(slice(first, None))
        self.periodic = [periodic_part(r, k.start) for r, k in zip(recordings, self.keep)]
        self.sigma_f = 1.0                                   # [N]
        self.sigma_theta = 1.0 / (prior.cable_stiffness * prior.pulley_radius)  # [rad]
        self.evaluations = 0

    def params(self, values) -> MotorCableParams:
        """MotorCableParams with the free parameters set to values (physical units)."""
        return replace(self.prior, **{n: float(v) for n, v in zip(self.free, values)})

    def simulate(self, p: MotorCableParams, rec: BenchRecording):
        """(f_pred [N], θ_pred [rad]) for one recording."""
        theta, _, f_pred = simulate_recording(p, rec, self.options.substeps)
        return f_pred, theta

    def errors(self, values):
        """Per recording: (f error [N], θ error [rad] or None), after the warm-up."""
        p = self.params(values)
        self.evaluations += 1
        out = []
        for rec, keep in zip(self.recordings, self.keep):
            f_pred, theta = self.simulate(p, rec)
            ef = f_pred[keep] - rec.f_out[keep]
            if self.options.force_offset:
                ef = ef - ef.mean()                    # load-cell zero offset, closed form
            et = None
            if self.use_theta:
                d = theta[keep] - rec.theta[keep]
                et = d - d.mean()                      # encoder zero offset, closed form
            out.append((ef, et))
        return out

    def residuals(self, values) -> np.ndarray:
        """Noise-weighted residual vector [-]: every f_out row, then every θ row."""
        errs = self.errors(values)
        parts = [ef / self.sigma_f for ef, _ in errs]
        if self.use_theta:
            parts += [et / self.sigma_theta for _, et in errs]
        return np.concatenate(parts)

    def force_rows(self) -> int:
        """Number of f_out rows at the head of the residual vector."""
        return sum(len(r) - k.start for r, k in zip(self.recordings, self.keep))

    def update_weights(self, values) -> None:
        """Re-estimate the output noise levels from the residuals (MATLAB's OutputWeight
        'noise').  With `options.effective_weights` each output's variance is multiplied by
        its residual autocorrelation inflation, so an output whose errors are strongly
        correlated (encoder quantization while the motor sticks) counts for the information
        it really carries, not for its sample count."""
        errs = self.errors(values)
        ef = np.concatenate([e for e, _ in errs])
        c = autocorrelation_inflation(ef) if self.options.effective_weights else 1.0
        self.sigma_f = max(float(np.sqrt(np.mean(ef ** 2) * c)), 1e-9)
        if self.use_theta:
            et = np.concatenate([t for _, t in errs])
            c = autocorrelation_inflation(et) if self.options.effective_weights else 1.0
            self.sigma_theta = max(float(np.sqrt(np.mean(et ** 2) * c)), 1e-15)


CARRIAGE_LINE = 1e3     # a carriage line: periodogram power above this × the noise level [-]
CARRIAGE_MARGIN = 5.0   # low-pass cutoff / highest carriage line [-]
CARRIAGE_SINES = 20     # the strongest carriage lines fitted as sines, not filtered [-]


def carriage_input(z: np.ndarray, dt: float) -> np.ndarray:
    """The measured carriage displacement z [m] as the model's input: its strongest lines
    fitted as sines, the rest low-passed (4th-order Butterworth, zero phase) at
    CARRIAGE_MARGIN × the highest frequency where z's Hann-windowed periodogram stands
    CARRIAGE_LINE above its noise level (the median above a quarter of the sample rate).
    The sensor's noise is an input error that k_cable multiplies (2 µm is 0.8 N at Table 1's
    stiffness) and, left in, biases b and τ_c; the carriage's own motion lies far below the
    cutoff.  Unchanged when the cutoff would pass
    0.4 × the sample rate (nothing to remove) or the record is too short to filter."""
    from scipy.signal import butter, sosfiltfilt
    n = z.shape[0]
    if n < 256 or np.ptp(z) == 0.0:
        return z
    x = np.arange(n)
    d = z - np.polyval(np.polyfit(x, z, 1), x)
    power = np.abs(np.fft.rfft(d * np.hanning(n))) ** 2
    freq = np.fft.rfftfreq(n, dt)
    level = float(np.median(power[freq > 0.25 / dt]))
    lines = np.flatnonzero(power > CARRIAGE_LINE * level)
    if level == 0.0 or lines.size == 0:
        return z
    cutoff = CARRIAGE_MARGIN * max(float(freq[lines[-1]]), 1.0 / (n * dt))
    if cutoff >= 0.4 / dt:
        return z
    # The carriage's strongest lines (local maxima of the periodogram), fitted as sines over
    # the whole record, are passed as they are; only the rest is low-passed.  A zero-phase
    # filter cannot know how z goes on beyond the record, and on the sines themselves its
    # end transients reach 20–90 µm (k_cable makes that newtons) in the last 0.5 s.
    peaks = lines[(lines > 0) & (lines < power.size - 1)]
    peaks = peaks[(power[peaks] >= power[peaks - 1]) & (power[peaks] >= power[peaks + 1])]
    peaks = peaks[np.argsort(-power[peaks])][:CARRIAGE_SINES]
    t = x * dt
    basis = [np.ones(n), t]
    for k in peaks:      # the line's frequency between bins (Gaussian interpolation)
        lo, mid, hi = np.log(np.maximum(power[k - 1:k + 2], 1e-300))
        curve = lo - 2.0 * mid + hi
        f = (k + (0.5 * (lo - hi) / curve if curve < 0.0 else 0.0)) / (n * dt)
        basis += [np.sin(2.0 * np.pi * f * t), np.cos(2.0 * np.pi * f * t)]
    basis = np.array(basis).T
    sines = basis @ np.linalg.lstsq(basis, z, rcond=None)[0]
    sos = butter(4, cutoff, fs=1.0 / dt, output='sos')
    rest = sosfiltfilt(sos, z - sines, padlen=min(n - 1, int(3.0 / (cutoff * dt))))
    return np.ascontiguousarray(sines + rest)


def simulate_recording(p: MotorCableParams, rec: BenchRecording, substeps: int):
    """(θ [rad], θ̇ [rad/s], f_out [N]) of Eq. 3 at the recording's samples, from rest at the
    static angle of the first ten samples' mean force.  Substep torques, when recorded, are
    replayed one plant substep each (BenchRecording.substep_inputs).  Otherwise each
    sample's torque is held over its interval (a DAC's zero-order hold) in `substeps`
    substeps, and a moving carriage (`carriage_input`) moves on within the interval: each
    substep holds z interpolated to its midpoint.  The load cell reads k_cable·(z + r·θ) at
    the sample instants."""
    fine = rec.substep_inputs()
    if fine is None and rec.z is None:
        z = np.zeros_like(rec.tau_in)
        theta0 = p.equilibrium_angle(float(np.mean(rec.f_out[:10])), 0.0)
        return simulate(rec.tau_in, z, rec.dt, substeps, p.as_array(), theta0, 0.0)
    if fine is None:
        z = carriage_input(rec.z, rec.dt)
        s = int(substeps)
        ahead = np.append(z[1:], 2.0 * z[-1] - z[-2]) - z
        tau = np.repeat(rec.tau_in, s)
        z_fine = (z[:, None] + ahead[:, None] * ((np.arange(s) + 0.5) / s)).ravel()
        h = rec.dt / s
    else:
        z = np.zeros_like(rec.tau_in) if rec.z is None else rec.z
        tau, z_fine, _, h = fine
        s = rec.tau_sub.shape[1]
    theta0 = p.equilibrium_angle(float(np.mean(rec.f_out[:10])), float(z[0]))
    theta, theta_dot, _ = simulate(tau, z_fine, h, 1, p.as_array(), theta0, 0.0)
    theta, theta_dot = theta[::s], theta_dot[::s]
    return theta, theta_dot, p.cable_stiffness * (z + p.pulley_radius * theta)


@dataclass
class GreyBoxResult:
    """Outcome of `fit_greybox`."""

    params: MotorCableParams
    prior: MotorCableParams
    free: tuple[str, ...]                 # parameters estimated
    held: tuple[str, ...]                 # freed but held at the prior: not identifiable
    grid_best: dict                       # initial guess from the grid search
    grid_cost: float
    grid_size: int
    rounds: list = field(default_factory=list)   # per NLS round: estimates, cost, at_bound
    converged: bool = False
    se: dict = field(default_factory=dict)           # white-residual standard errors
    se_corrected: dict = field(default_factory=dict)  # inflated for autocorrelation
    correlation: np.ndarray | None = None
    inflation: dict = field(default_factory=dict)  # autocorrelation inflation per output
    identifiability: dict = field(default_factory=dict)
    sigma_f: float = 0.0                  # load-cell residual level [N]
    sigma_theta: float | None = None      # encoder residual level [rad]
    use_theta: bool = False
    evaluations: int = 0
    fit_metrics: list = field(default_factory=list)
    substeps: int = 2                     # plant substeps per sample the estimates hold for
    discretisation: list = field(default_factory=list)  # per substep check: shifts in SE
    # per parameter held at a given value (not estimated): how far an error of
    # HELD_DOUBT in it would move each estimate, in corrected standard errors
    held_sensitivity: dict = field(default_factory=dict)


def log_grid(center: float, span: float, points: int) -> np.ndarray:
    """points log-spaced values from center/span to center·span (center if center = 0)."""
    if center == 0.0:
        return np.array([0.0])
    if points == 1:
        return np.array([center])
    return center * np.logspace(-np.log10(span), np.log10(span), points)


def grid_search(problem: Problem, names: tuple[str, ...]):
    """Lowest-cost grid point over log grids of `names` around the prior; (best, cost, size)."""
    opts = problem.options
    grids = [log_grid(getattr(problem.prior, n), opts.grid_span, opts.grid_points)
             for n in names]
    total = int(np.prod([g.size for g in grids]))
    saved = problem.free
    problem.free = names
    best, best_cost = None, np.inf
    try:
        bar = _progress(total, 'grid search', opts.progress)
        for values in itertools.product(*grids):
            r = problem.residuals(values)
            cost = float(r @ r)
            if cost < best_cost:
                best, best_cost = values, cost
            bar.update(1)
        bar.close()
    finally:
        problem.free = saved
    return dict(zip(names, map(float, best))), best_cost, total


def jacobian(problem: Problem, values: np.ndarray, step: float) -> np.ndarray:
    """Central-difference Jacobian of the weighted residuals w.r.t. log-relative parameter
    changes (column j = ∂r/∂(δp_j/p_j)) [-]."""
    cols = []
    for j in range(values.size):
        up, dn = values.copy(), values.copy()
        up[j] *= 1.0 + step
        dn[j] *= 1.0 - step
        cols.append((problem.residuals(up) - problem.residuals(dn)) / (2.0 * step))
    return np.column_stack(cols)


def covariance(jac: np.ndarray, residual: np.ndarray, blocks=None):
    """Covariance of the relative parameter changes.

    Without blocks: σ² (JᵀJ)⁻¹ (white residuals).  blocks: list of (row slice, inflation) per
    output; the sandwich (JᵀJ)⁻¹ [Σ_o c_o σ_o² J_oᵀJ_o] (JᵀJ)⁻¹ then accounts for each output's
    own noise level σ_o² and autocorrelation inflation c_o.  (JᵀJ)⁻¹ from `gram_inverse`.
    """
    n, p = jac.shape
    bread = gram_inverse(jac)
    if blocks is None:
        s2 = float(residual @ residual) / max(n - p, 1)
        return s2 * bread
    meat = np.zeros((p, p))
    for rows, inflation in blocks:
        j, e = jac[rows], residual[rows]
        s2 = float(e @ e) / max(e.size - p, 1)
        meat += inflation * s2 * (j.T @ j)
    return bread @ meat @ bread


def period_inflation(problem: Problem, residual: np.ndarray) -> float:
    """Variance inflation of one output's residual rows (every recording's, in order) from
    their repetition between the periods of a periodic excitation [-]: per recording
    1 + (m − 1)·ρ, m the periods its fitted rows span and ρ ≥ 0 the mean correlation between
    different periods (over those in which torque and carriage repeat), pooled by rows.  The
    motion repeats with the excitation, and with it an encoder's quantisation error: three
    periods of θ then carry about one period's information, which no short-lag
    autocorrelation shows.  1 without a periodic excitation."""
    total, at = 0.0, 0
    for rec, keep, part in zip(problem.recordings, problem.keep, problem.periodic):
        n = len(rec) - keep.start
        e, at = residual[at:at + n], at + n
        factor = 1.0
        if part is not None:
            m, period = part.periods, part.length
            first = part.start - keep.start
            seg = e[first:first + m * period].reshape(m, period)
            seg = seg - seg.mean()
            together, own = seg.sum(axis=0), float(np.sum(seg ** 2))
            rho = (float(together @ together) - own) / ((m - 1) * own) if own > 0 else 0.0
            factor = 1.0 + (n / period - 1.0) * max(rho, 0.0)
        total += factor * n
    return total / max(at, 1)


def output_blocks(problem: Problem, residual: np.ndarray):
    """(row slice, variance inflation) of each fitted output: its short-lag autocorrelation
    times its repetition between excitation periods (`period_inflation`)."""
    nf = problem.force_rows()
    rows = [slice(0, nf)] + ([slice(nf, None)] if problem.use_theta else [])
    return [(r, autocorrelation_inflation(residual[r]) * period_inflation(problem, residual[r]))
            for r in rows]


def relative_se(problem: Problem, values: np.ndarray, step: float):
    """(Jacobian, relative covariance white, relative covariance corrected, blocks)."""
    jac = jacobian(problem, values, step)
    res = problem.residuals(values)
    blocks = output_blocks(problem, res)
    return jac, covariance(jac, res), covariance(jac, res, blocks), blocks


@one_blas_thread
def fit_greybox(recordings: list[BenchRecording], prior: MotorCableParams,
                options: FitOptions | None = None) -> GreyBoxResult:
    """Identify the free parameters of Eq. 3 from bench recordings (see module docstring)."""
    options = options or FitOptions()
    problem = Problem(recordings, prior, options)
    names = tuple(options.free)
    guess, guess_cost, size = grid_search(problem, names)
    logger.info('grid search (%d points): initial guess %s, cost %.6g', size, guess, guess_cost)
    start = replace(prior, **guess)

    problem.prior = start
    problem.free = names
    problem.update_weights(np.array([guess[n] for n in names]))
    held = ()
    rounds, converged = [], False
    while True:
        estimated = tuple(n for n in names if n not in held)
        if not estimated:
            raise ValueError('none of the free parameters is identifiable from these recordings')
        problem.prior = replace(start, **{n: getattr(prior, n) for n in held})
        problem.free = estimated
        x = np.array([getattr(problem.prior, n) for n in estimated])
        x, converged = _nls_rounds(problem, x, options, rounds)
        start = problem.params(x)
        problem.prior = start
        # An estimate the data do not determine at the optimum is held at its prior value and
        # the rest refitted (checked at the optimum, not at the grid guess, where a parameter
        # can look undetermined only because the others are still far off).
        more = _unidentifiable(problem, estimated, options, 'the optimum')
        if not more:
            break
        held = held + more

    checks = []
    while True:
        jac, cov_white, cov_rel, blocks = relative_se(problem, x, options.jacobian_step)
        shift = discretisation_shift(problem, x, jac, cov_rel)
        checks.append({'substeps': problem.options.substeps,
                       'shift_in_se': dict(zip(estimated, map(float, shift)))})
        refine = np.max(np.abs(shift), initial=0.0) > SUBSTEP_SHIFT
        if not refine or 2 * problem.options.substeps > MAX_SUBSTEPS:
            if refine:
                logger.warning('estimates still move by %.2g standard errors with the substeps '
                               'at %d substeps (the most tried): they carry a discretisation '
                               'error beyond their standard errors', np.max(np.abs(shift)),
                               problem.options.substeps)
            break
        problem.options = replace(problem.options, substeps=2 * problem.options.substeps)
        logger.info('estimates move by %.2g standard errors with the substeps: refitting at %d',
                    np.max(np.abs(shift)), problem.options.substeps)
        x, converged = _nls_rounds(problem, x, problem.options, rounds)
        problem.prior = problem.params(x)

    final = problem.params(x)
    se_white = np.sqrt(np.clip(np.diag(cov_white), 0.0, None))
    se_rel = np.sqrt(np.clip(np.diag(cov_rel), 0.0, None))
    se = {n: float(s * v) for n, s, v in zip(estimated, se_white, x)}
    se_c = {n: float(s * v) for n, s, v in zip(estimated, se_rel, x)}
    with np.errstate(invalid='ignore', divide='ignore'):
        corr = cov_rel / np.outer(se_rel, se_rel)
    inflation = {('f_out', 'theta')[i]: float(c) for i, (_, c) in enumerate(blocks)}
    result = GreyBoxResult(final, prior, estimated, held, guess, guess_cost, size, rounds,
                           converged, se, se_c, corr, inflation, sigma_f=problem.sigma_f,
                           sigma_theta=problem.sigma_theta if problem.use_theta else None,
                           use_theta=problem.use_theta, evaluations=problem.evaluations,
                           substeps=problem.options.substeps, discretisation=checks)
    result.held_sensitivity = held_sensitivity(problem, x, jac, cov_rel)
    from rths_nodes.sysid.identifiability import assess
    result.identifiability = assess(result, jac, recordings, problem.options)
    return result


HELD_DOUBT = 0.1      # relative error assumed in a parameter the fit holds (a datasheet's) [-]
KNOWN = ('pulley_radius',)   # measured geometry: held, and not doubted


def held_sensitivity(problem: Problem, x: np.ndarray, jac: np.ndarray,
                     cov_rel: np.ndarray) -> dict:
    """{held parameter: {estimate: shift [SE]}}: what an error of HELD_DOUBT (relative) in each
    parameter the fit holds at a given value (inertia by default, and those held as not
    identifiable) would do to the estimates, linearised at the optimum x as for the
    discretisation (δ = −(JᵀJ)⁻¹Jᵀ(r(p_h·(1 + doubt)) − r(p_h))).  The standard errors
    assume the held values exact: a shift of several SE here means an estimate is only as
    good as the held value."""
    base = problem.residuals(x)
    pinv = np.linalg.pinv(jac)
    se = np.sqrt(np.clip(np.diag(cov_rel), 0.0, None))
    prior = problem.prior
    out = {}
    for name in PARAMETERS:
        value = getattr(prior, name)
        if name in problem.free or name in KNOWN or value == 0.0:
            continue
        problem.prior = replace(prior, **{name: value * (1.0 + HELD_DOUBT)})
        try:
            moved = problem.residuals(x)
        finally:
            problem.prior = prior
        with np.errstate(invalid='ignore', divide='ignore'):
            shift = np.where(se > 0.0, -pinv @ (moved - base) / se, 0.0)
        out[name] = dict(zip(problem.free, map(float, shift)))
    return out


SUBSTEP_SHIFT = 0.5   # a discretisation shift above this many standard errors refines [-]
MAX_SUBSTEPS = 32     # the finest substeps the check tries [-]


def discretisation_shift(problem: Problem, x: np.ndarray, jac: np.ndarray,
                         cov_rel: np.ndarray) -> np.ndarray:
    """Per estimate, the change that doubling the substeps would make, linearised at the
    optimum x (δ = −(JᵀJ)⁻¹Jᵀ(r_2s − r_s), J over relative changes), in corrected standard
    errors [-].  Zero for recordings replayed at their recorded substep rate."""
    base = problem.residuals(x)
    options = problem.options
    problem.options = replace(options, substeps=2 * options.substeps)
    try:
        finer = problem.residuals(x)
    finally:
        problem.options = options
    delta = -np.linalg.pinv(jac) @ (finer - base)
    se = np.sqrt(np.clip(np.diag(cov_rel), 0.0, None))
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(se > 0.0, delta / se, 0.0)


def _unidentifiable(problem: Problem, names, options: FitOptions, where: str) -> tuple:
    """Parameters in names whose corrected relative standard error exceeds the limit."""
    if options.keep_unidentifiable:
        return ()
    problem.free = tuple(names)
    x = np.array([getattr(problem.prior, n) for n in names])
    _, _, cov_rel, _ = relative_se(problem, x, options.jacobian_step)
    rse = np.sqrt(np.clip(np.diag(cov_rel), 0.0, None))
    held = tuple(n for n, s in zip(names, rse) if s > options.unidentifiable_rse)
    for n in held:
        logger.warning('%s is not identifiable from these data (relative standard error %.3g '
                       'at %s): held at its prior value', n, rse[names.index(n)], where)
    return held


def _nls_rounds(problem: Problem, x: np.ndarray, options: FitOptions, rounds: list):
    """Bounded least squares within ±bound_fraction of x, re-centred until converged."""
    estimated = problem.free
    converged = False
    bar = _progress(options.max_rounds, 'grey-box fit', options.progress)
    for _ in range(options.max_rounds):
        lo, hi = x * (1.0 - options.bound_fraction), x * (1.0 + options.bound_fraction)
        sol = least_squares(lambda u: problem.residuals(u * x), np.ones_like(x),
                            bounds=(lo / x, hi / x), method='trf', x_scale=1.0,
                            diff_step=options.jacobian_step, xtol=1e-10, ftol=1e-10,
                            gtol=1e-10, max_nfev=200)
        x_new = sol.x * x
        rel = np.abs(x_new / x - 1.0)
        change = float(np.max(rel))
        # White-noise standard errors from the solver's Jacobian: a move far below one standard
        # error is noise, not progress (an undetermined parameter wanders between bounds).
        cov = covariance(sol.jac, sol.fun)
        rse = np.sqrt(np.clip(np.diag(cov), 0.0, None)) / np.maximum(sol.x, 1e-300)
        settled = (rel < options.tolerance) | (rel < 0.25 * rse)
        at_bound = [n for n, u in zip(estimated, sol.x)
                    if min(abs(u - (1 - options.bound_fraction)),
                           abs(u - (1 + options.bound_fraction))) < 1e-6]
        problem.update_weights(x_new)
        r = problem.residuals(x_new)
        rounds.append({'round': len(rounds) + 1, 'free': list(estimated),
                       'estimates': dict(zip(estimated, map(float, x_new))),
                       'cost': float(r @ r), 'max_relative_change': change,
                       'at_bound': at_bound, 'nfev': int(sol.nfev),
                       'settled': [n for n, ok in zip(estimated, settled) if ok],
                       'sigma_f': problem.sigma_f})
        logger.info('NLS round %d: %s, max change %.3g, at bound %s', len(rounds),
                    rounds[-1]['estimates'], change, at_bound)
        x = x_new
        bar.update(1)
        bar.set_postfix(change=f'{change:.2g}')
        if settled.all():
            converged = True
            break
        # Near the optimum (noise level no longer improving) a parameter the data do not
        # determine only wanders between bounds: stop, so the caller can hold it and refit.
        if (len(rounds) > 1 and not options.keep_unidentifiable
                and abs(rounds[-2]['sigma_f'] / problem.sigma_f - 1.0) < 0.01):
            blocks = output_blocks(problem, sol.fun)
            rse_c = np.sqrt(np.clip(np.diag(covariance(sol.jac, sol.fun, blocks)), 0.0, None)) \
                / np.maximum(sol.x, 1e-300)
            if np.any(rse_c > options.unidentifiable_rse):
                break
    else:
        logger.warning('grey-box fit did not converge in %d rounds', options.max_rounds)
    bar.close()
    return x, converged


def _progress(total: int, desc: str, enabled: bool):
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, disable=not enabled, leave=False)


def predict(params: MotorCableParams, rec: BenchRecording, substeps: int = 2):
    """Simulated load-cell force f_pred [N] and θ [rad] for a recording (start as in the fit)."""
    opts = FitOptions(progress=False, substeps=substeps)
    return Problem([rec], params, replace(opts, warmup=0.0)).simulate(params, rec)


def metrics(params: MotorCableParams, rec: BenchRecording, substeps: int = 2,
            warmup: float = 1.0) -> dict:
    """Fit quality on one recording after the warm-up: RMSE [N], normalized L2 error
    ‖f_pred − f_out‖/‖f_out‖ [%], MATLAB's NRMSE fit 100(1 − ‖e‖/‖f_out − mean‖) [%]."""
    f_pred, _ = predict(params, rec, substeps)
    keep = slice(int(np.ceil(warmup / rec.dt - 1e-9)), None)
    e = f_pred[keep] - rec.f_out[keep]
    f = rec.f_out[keep]
    return {'path': rec.path, 'samples': int(e.size),
            'rmse': float(np.sqrt(np.mean(e ** 2))),
            'normalized_l2_percent': float(100.0 * np.linalg.norm(e) / np.linalg.norm(f)),
            'nrmse_fit_percent': float(100.0 * (1.0 - np.linalg.norm(e)
                                                / np.linalg.norm(f - f.mean()))),
            'max_abs_error': float(np.max(np.abs(e)))}
