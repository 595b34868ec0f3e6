"""Virtual bench: the motor/cable plant of Eq. 3 on the linear test bed, making recordings of
the paper's identification protocols (§4).

Plant.  `rths_nodes.motor_model.simulate` (exact ZOH, set-valued Coulomb friction), with the
carriage fixed (z = 0) or driven (z(t) given).  The command torque is held over each sample
interval; the plant is integrated in `substeps` substeps per sample.

Protocols.
  ramp       linear torque ramp 0 → 30 N m over 60 s (the static stiffness test)
  multisine  flat-spectrum multisine designed here: lines at k·f0 inside 0.2–1.25 Hz, torque
             scaled to exactly 24–28 N m, R phase realizations × P periods, each period an
             exact whole number of samples (so periods repeat bit for bit in the input)

Sensors.  Load cell: f_out + Gaussian noise (0.27 N rms default).  Encoder: θ quantized to
`encoder_counts` per revolution (0 = ideal), with an arbitrary zero offset (a real encoder is
not zeroed where the line is just taut).  Every random draw comes from one seeded
numpy Generator: same options and seed, same recording.

Static versus dynamic line stiffness (what the ramp test sees).  A synthetic line (Dyneema) is
viscoelastic: its stiffness under slow loading is far below its dynamic stiffness (paper: 2.501e4
N/m from the ramp, 3.69e5 N/m from the multisine fit), and a line that starts slack or only
lightly pretensioned first straightens (a soft "toe").  The bench models the ramp test as
  - the Eq. 3 plant with k_cable = `static_stiffness` (the quasi-static line stiffness), and
  - a toe of length `toe_length` x_t [m]: the classic fibre toe law
        f = k_s x² / (2 x_t)   for 0 ≤ x ≤ x_t,     f = k_s (x − x_t/2)   for x > x_t,
    i.e. the extra take-up x_toe(f) = x(f) − f/k_s of the straightening line is added to the
    drum rotation the encoder sees (θ_enc = θ + x_toe/r).  The toe ends at f_t = k_s x_t/2 and
    the line after it is f = k_s (x − x0) with x0 = x_t/2 exactly, which is what the ramp tool
    must find.  The toe is superposed kinematically, which is exact for the quasi-static
    ramp (inertia and damping torques are < 0.1 % of τ there); the multisine tests run with the
    line pretensioned far beyond the toe and the dynamic stiffness (Table 1).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from rths_nodes.bench_io import BenchRecording
from rths_nodes import actuator_mechanisms
from rths_nodes.motor_model import MotorCableParams, simulate

logger = logging.getLogger(__name__)

PAPER_STATIC_STIFFNESS = 2.501e4   # k from the paper's ramp fit [N/m]


@dataclass(frozen=True)
class SensorOptions:
    """Load-cell and encoder models."""

    force_noise: float = 0.27            # load-cell noise, standard deviation [N]
    encoder_counts: int = 2 ** 20        # encoder counts per revolution (0: no quantization)
    encoder_offset: float = 0.0          # encoder reading where the line is just taut [rad]
    record_theta: bool = True            # write the encoder column


@dataclass(frozen=True)
class MultisineDesign:
    """A periodic flat-spectrum multisine torque [N m]."""

    f_min: float = 0.2                   # lowest excited frequency [Hz]
    f_max: float = 1.25                  # highest excited frequency [Hz]
    f0: float = 0.05                     # frequency resolution = 1 / period [Hz]
    tau_min: float = 24.0                # torque range [N m]
    tau_max: float = 28.0
    realizations: int = 3                # independent phase realizations [-]
    periods: int = 3                     # periods per realization [-]
    phases: str = 'random'               # 'random' (uniform phases) or 'schroeder'

    @property
    def period(self) -> float:
        """Period [s]."""
        return 1.0 / self.f0

    def harmonics(self) -> np.ndarray:
        """Excited harmonic numbers k (frequencies k·f0 within [f_min, f_max])."""
        k_lo = int(np.ceil(self.f_min / self.f0 - 1e-9))
        k_hi = int(np.floor(self.f_max / self.f0 + 1e-9))
        if k_hi < k_lo or k_lo < 1:
            raise ValueError(f'no multisine line k·{self.f0} Hz inside '
                             f'{self.f_min}–{self.f_max} Hz')
        return np.arange(k_lo, k_hi + 1)


def design_multisine(design: MultisineDesign, sample_rate: float, rng: np.random.Generator
                     ) -> list[np.ndarray]:
    """Torque records [N m], one per realization, each `periods` exact periods long.

    A period is N = sample_rate / f0 samples (must be an integer).  Random phases are drawn
    from rng; Schroeder phases φ_k = −π k (k−1) / K give one low-crest-factor realization.
    Each realization is scaled so its torque spans exactly [tau_min, tau_max].
    """
    if design.tau_max <= design.tau_min:
        raise ValueError('multisine tau_max must exceed tau_min')
    if design.realizations < 1 or design.periods < 1:
        raise ValueError('multisine needs at least one realization and one period')
    samples = sample_rate / design.f0
    n_period = int(round(samples))
    if abs(samples - n_period) > 1e-9 * samples:
        raise ValueError(f'sample rate {sample_rate} Hz is not a whole multiple of f0 = '
                         f'{design.f0} Hz: the multisine period would not be exact')
    k = design.harmonics()
    if k[-1] >= n_period / 2:
        raise ValueError('multisine lines above the Nyquist frequency')
    if design.phases == 'schroeder' and design.realizations > 1:
        raise ValueError('Schroeder phases give a single realization; use phases=random')
    if design.phases not in ('random', 'schroeder'):
        raise ValueError(f'unknown multisine phases {design.phases!r}')
    n = np.arange(n_period)
    out = []
    for _ in range(design.realizations):
        if design.phases == 'random':
            phi = rng.uniform(0.0, 2.0 * np.pi, k.size)
        else:
            j = np.arange(1, k.size + 1)
            phi = -np.pi * j * (j - 1) / k.size
        # Exactly periodic on the sample grid: the phase of line k advances 2π k per period.
        s = np.cos(2.0 * np.pi * np.outer(n, k) / n_period + phi).sum(axis=1)
        s = (s - s.min()) / (s.max() - s.min())
        one = design.tau_min + (design.tau_max - design.tau_min) * s
        out.append(np.tile(one, design.periods))
    return out


def ramp_torque(sample_rate: float, tau_end: float = 30.0, duration: float = 60.0
                ) -> np.ndarray:
    """Linear torque ramp 0 → tau_end [N m] over duration [s], sampled at sample_rate [Hz]."""
    n = int(round(duration * sample_rate)) + 1
    return np.linspace(0.0, tau_end, n)


def toe_take_up(f: np.ndarray, static_stiffness: float, toe_length: float) -> np.ndarray:
    """Extra line take-up x_toe [m] at force f [N] in the toe law (see module docstring)."""
    if toe_length <= 0.0:
        return np.zeros_like(f)
    f = np.maximum(f, 0.0)
    f_toe = static_stiffness * toe_length / 2.0
    x = np.where(f <= f_toe, np.sqrt(2.0 * toe_length * f / static_stiffness),
                 f / static_stiffness + toe_length / 2.0)
    return x - f / static_stiffness


def run_bench(params: MotorCableParams, tau_in: np.ndarray, sample_rate: float,
              rng: np.random.Generator, sensors: SensorOptions = SensorOptions(),
              z: np.ndarray | None = None, substeps: int = 10, f_initial: float | None = None,
              toe_length: float = 0.0, path: str = '<virtual bench>',
              mechanisms: dict | None = None) -> BenchRecording:
    """Simulate one bench recording of torque record tau_in [N m].

    mechanisms: physics beyond Eq. 3 the bench's actuator has ({name: {parameter: value}},
    rths_nodes.actuator_mechanisms), e.g. an actuator a diagnosis should find; None or {}:
    Eq. 3 alone.

    z [m]: carriage displacement (None: fixed, z = 0, and no z column).  The motor starts at
    rest carrying f_initial [N] (default: static force of the first torque sample).
    toe_length [m]: toe of the line (ramp test), see module docstring.
    """
    dt = 1.0 / sample_rate
    tau_in = np.ascontiguousarray(tau_in, dtype=np.float64)
    z_sim = np.zeros_like(tau_in) if z is None else np.ascontiguousarray(z, dtype=np.float64)
    if z_sim.shape != tau_in.shape:
        raise ValueError(f'z has {z_sim.shape[0]} samples, tau_in {tau_in.shape[0]}')
    if f_initial is None:
        f_initial = max(float(tau_in[0]) / params.pulley_radius, 0.0)
    theta0 = params.equilibrium_angle(f_initial, float(z_sim[0]))
    if mechanisms or z is not None:
        # a bench carriage moves on within each sample (each substep sees z at its midpoint),
        # as every fit of these recordings assumes; held over the sample, as the rig's
        # actuator holds it, the line would lag by dt/2 (k·ż·dt/2: 20 N RMS at 25 mm and
        # 0.5 Hz, sampled at 500 Hz)
        z_dot = np.gradient(z_sim, dt) if z_sim.shape[0] > 1 else np.zeros_like(z_sim)
        theta, _, f_true, _ = actuator_mechanisms.simulate(
            tau_in, z_sim, z_dot, dt, int(substeps), params.as_array(),
            actuator_mechanisms.mechanism_vector(mechanisms or {}), theta0, 0.0, z is not None)
    else:
        theta, _, f_true = simulate(tau_in, z_sim, dt, int(substeps), params.as_array(),
                                    theta0, 0.0)
    theta_enc = theta + toe_take_up(f_true, params.cable_stiffness, toe_length) \
        / params.pulley_radius + sensors.encoder_offset
    if sensors.encoder_counts:
        q = 2.0 * np.pi / sensors.encoder_counts
        theta_enc = np.round(theta_enc / q) * q
    f_meas = f_true + sensors.force_noise * rng.standard_normal(f_true.shape[0])
    t = np.arange(tau_in.shape[0]) * dt
    return BenchRecording(path, t, tau_in.copy(), f_meas,
                          theta_enc if sensors.record_theta else None,
                          None if z is None else z_sim.copy())


def ramp_recording(params: MotorCableParams, sample_rate: float, rng: np.random.Generator,
                   sensors: SensorOptions = SensorOptions(),
                   static_stiffness: float = PAPER_STATIC_STIFFNESS, toe_length: float = 4e-3,
                   tau_end: float = 30.0, duration: float = 60.0, substeps: int = 10,
                   path: str = 'ramp', mechanisms: dict | None = None) -> BenchRecording:
    """The static stiffness test: torque ramp 0 → tau_end [N m] over duration [s], line with
    quasi-static stiffness static_stiffness [N/m] and a toe of toe_length [m]."""
    quasi_static = replace(params, cable_stiffness=static_stiffness)
    return run_bench(quasi_static, ramp_torque(sample_rate, tau_end, duration), sample_rate, rng,
                     sensors, substeps=substeps, f_initial=0.0, toe_length=toe_length,
                     path=path, mechanisms=mechanisms)


def smoothstep(s: np.ndarray) -> np.ndarray:
    """0 → 1 as s goes 0 → 1 (clipped outside), with zero first and second derivatives at
    both ends (order 5): a carriage eased in from rest by it starts without a step in
    velocity or acceleration."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def multisine_recordings(params: MotorCableParams, sample_rate: float,
                         rng: np.random.Generator, design: MultisineDesign = MultisineDesign(),
                         sensors: SensorOptions = SensorOptions(), substeps: int = 10,
                         z_amplitude: float = 0.0, z_frequency: float = 0.5,
                         path: str = 'multisine', mechanisms: dict | None = None
                         ) -> list[BenchRecording]:
    """The dynamic tests: one recording per multisine phase realization.

    z_amplitude [m] > 0 drives the carriage sinusoidally at z_frequency [Hz] (the experiment that
    separates θ from z, identifying k_motor), eased in from rest over its first period
    (smoothstep: no step in velocity, so the record starts with the plant at rest, as the fits
    assume); 0 keeps it fixed.
    """
    out = []
    for j, tau in enumerate(design_multisine(design, sample_rate, rng)):
        z = None
        if z_amplitude > 0.0:
            t = np.arange(tau.shape[0]) / sample_rate
            z = z_amplitude * smoothstep(t * z_frequency) * np.sin(2.0 * np.pi * z_frequency * t)
        out.append(run_bench(params, tau, sample_rate, rng, sensors, z=z, substeps=substeps,
                             path=f'{path}_r{j + 1}', mechanisms=mechanisms))
    return out


def moved_multisine_recording(seed: int, force_noise: float = 0.5):
    """(true parameters, recording) of the bench that the independent truth plant's runs are
    compared with: Table 1 moved as validation.truth_plant.moved_parameters moves it (seeded,
    ±15 %), 1 kHz, one 0.2–1.25 Hz multisine of 5 s period three times, the carriage driven
    at 0.5 Hz with 20 mm, load-cell noise `force_noise` [N], the carriage measured exactly."""
    from rths_nodes.validation.truth_plant import moved_parameters
    truth = MotorCableParams(**moved_parameters(seed))
    rec = multisine_recordings(truth, 1000.0, np.random.default_rng(seed),
                               MultisineDesign(realizations=1, periods=3, f0=0.2),
                               SensorOptions(force_noise=force_noise), z_amplitude=0.02,
                               path=f'own_{seed}')[0]
    return truth, rec
