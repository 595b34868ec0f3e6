"""Truth-plant generator: bench recordings of Eq. 3 with hidden mechanisms.

The truth plant is the actuator family's augmented kernel (`families.actuator`) run with twice
the substeps the diagnosis uses, from Table-1 parameters plus the hidden mechanisms.  The
recording is what the bench would give: a torque command (a 3 s ramp-in from zero tension to
the operating torque, then `periods` periods of a 0.2–1.2 Hz multisine spanning 24–28 N m, the
paper's test), the carriage fixed (z = 0) or moving (a periodic 0.2/0.4/0.6 Hz multisine of
±20 mm, the "varying loading rates" test), and load-cell force, encoder angle and carriage
position with measurement noise.  The diagnosis sees only the written CSV and the nominal.

`MAGNITUDES` gives, per library mechanism, one value near the detection limit and one well
above it (found with this generator and the default noise; see
scripts/concealed_effects_table.py), and the carriage conditions under which the bench can
reveal it at all.
"""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field

import numpy as np

from rths_nodes.bench_io import BenchRecording, write_bench_recording_csv
from rths_nodes.diagnosis.families.actuator import mechanism_vector, simulate_augmented
from rths_nodes.motor_model import MotorCableParams

logger = logging.getLogger(__name__)

DT = 1e-3              # sample interval [s]
PERIOD = 5.0           # multisine period [s] (0.2 Hz resolution)
RAMP = 3.0             # ramp-in from zero torque [s]
TAU_MEAN = 26.0        # operating torque [N m]
TAU_SPAN = 2.0         # multisine peak deviation [N m] (24–28 N m)
Z_AMPLITUDE = 0.02     # carriage peak displacement, moving carriage [m]
NOISE = {'f_out': 0.5, 'theta': 2e-6, 'z': 1e-6}   # [N], [rad], [m] standard deviations
TRUTH_SUBSTEPS = 8

# mechanism: (near-limit parameters, well-above parameters, carriages that reveal it)
MAGNITUDES = {
    'coulomb_friction': ({'delta_tau_c': 0.04}, {'delta_tau_c': 0.3}, ('fixed', 'moving')),
    'stribeck_friction': ({'tau_s': 0.1, 'v_s': 0.005}, {'tau_s': 0.5, 'v_s': 0.005},
                          ('fixed', 'moving')),
    'viscous_friction': ({'delta_b': 0.6}, {'delta_b': 6.0}, ('moving',)),
    'quadratic_friction': ({'coefficient': 1.0}, {'coefficient': 10.0}, ('moving',)),
    'cable_damping': ({'coefficient': 2000.0}, {'coefficient': 20000.0}, ('fixed', 'moving')),
    'cable_viscoelastic': ({'k2': 8000.0, 'tau_v': 0.5}, {'k2': 80000.0, 'tau_v': 0.5},
                           ('fixed', 'moving')),
    'slack': ({'length': 2e-5}, {'length': 5e-4}, ('fixed', 'moving')),
    'stiffness_hardening': ({'k3': 2e9}, {'k3': 2e10}, ('fixed', 'moving')),
    'time_delay': ({'delay': 0.0015}, {'delay': 0.01}, ('fixed', 'moving')),
    'input_saturation': ({'tau_max': 27.8}, {'tau_max': 27.0}, ('fixed', 'moving')),
    'offset': ({'f0': 0.05}, {'f0': 1.0}, ('fixed', 'moving')),
}


@dataclass
class Case:
    """One concealed-effect recording to generate."""

    name: str
    hidden: dict = field(default_factory=dict)     # mechanism → parameters
    moving: bool = False
    seed: int = 0
    periods: int = 3


def excitation(periods: int, rng: np.random.Generator, moving: bool):
    """Torque command [N m] and true carriage position [m] at DT."""
    n_ramp = int(round(RAMP / DT))
    n_per = int(round(PERIOD / DT))
    t = np.arange(n_per) * DT
    lines = np.arange(1, 7)          # 0.2 … 1.2 Hz
    phases = rng.uniform(0, 2 * np.pi, lines.size)
    ms = np.sum(np.sin(2 * np.pi * lines[:, None] * t / PERIOD + phases[:, None]), axis=0)
    ms = ms / np.max(np.abs(ms)) * TAU_SPAN
    first = ms[0]
    ramp = np.linspace(0.0, TAU_MEAN + first, n_ramp, endpoint=False)
    tau = np.concatenate([ramp, np.tile(TAU_MEAN + ms, periods)])
    if moving:
        zl = np.arange(1, 4)
        zp = rng.uniform(0, 2 * np.pi, zl.size)
        tt = (np.arange(n_ramp + periods * n_per) - n_ramp) * DT
        zs = np.sum(np.sin(2 * np.pi * zl[:, None] * tt / PERIOD + zp[:, None]), axis=0)
        zs = zs / np.max(np.abs(zs[n_ramp:])) * Z_AMPLITUDE
        # carriage eased from rest onto the periodic motion during the ramp (smoothstep)
        s = np.clip(np.arange(tt.size) / n_ramp, 0.0, 1.0)
        z = zs * s * s * s * (10 - 15 * s + 6 * s * s)
    else:
        z = np.zeros_like(tau)
    return tau, z


def generate(case: Case, params: MotorCableParams | None = None) -> BenchRecording:
    """Simulate the truth plant for `case` and return the noisy bench recording."""
    params = params or MotorCableParams()
    rng = np.random.default_rng(case.seed)
    tau, z = excitation(case.periods, rng, case.moving)
    z_dot = np.gradient(z, DT)
    theta0 = -z[0] / params.pulley_radius      # line just taut at zero torque
    theta, _, f_out, _ = simulate_augmented(tau, z, z_dot, DT, TRUTH_SUBSTEPS,
                                            params.as_array(), mechanism_vector(case.hidden),
                                            float(theta0))
    t = np.arange(tau.size) * DT
    return BenchRecording(case.name, t, tau,
                          f_out + NOISE['f_out'] * rng.standard_normal(t.size),
                          theta + NOISE['theta'] * rng.standard_normal(t.size),
                          z + NOISE['z'] * rng.standard_normal(t.size) if case.moving else None)


def write_case(case: Case, directory: str) -> str:
    """Generate `case` and write it as CSV in `directory`; returns the path."""
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, f'{case.name}.csv')
    rec = generate(case)
    rec.path = path
    write_bench_recording_csv(rec, path)
    return path


def cases(mechanisms=None, seeds=(0, 1, 2), carriages=('fixed', 'moving'),
          levels=('near', 'strong'), nulls: int = 3, pairs=None) -> list[Case]:
    """The sweep: each mechanism at each level/seed/revealing carriage, nulls, and pairs."""
    out = []
    for mech in mechanisms or MAGNITUDES:
        near, strong, where = MAGNITUDES[mech]
        for level in levels:
            for carriage in carriages:
                if carriage not in where:
                    continue
                for seed in seeds:
                    out.append(Case(f'{mech}-{level}-{carriage}-s{seed}',
                                    {mech: near if level == 'near' else strong},
                                    carriage == 'moving', seed))
    for i in range(nulls):
        for carriage in carriages:
            out.append(Case(f'null-{carriage}-s{i}', {}, carriage == 'moving', 100 + i))
    for a, b in pairs or ():
        for carriage in carriages:
            if carriage in MAGNITUDES[a][2] and carriage in MAGNITUDES[b][2]:
                out.append(Case(f'{a}+{b}-{carriage}', {a: MAGNITUDES[a][1],
                                                        b: MAGNITUDES[b][1]},
                                carriage == 'moving', 7))
    return out
