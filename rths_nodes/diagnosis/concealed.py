"""Truth-plant generator: bench recordings of Eq. 3 with hidden mechanisms.

The truth plant is the actuator family's augmented kernel (`families.actuator`) run with
TRUTH_SUBSTEPS = 8 substeps per sample, from Table-1 parameters plus the hidden mechanisms,
or twice the diagnosis's `auto_substeps` when that is more (a speed-dependent friction law,
strong cable damping on a moving carriage).  The
recording is what the bench would give: a torque command (a 3 s ramp-in from zero tension to
the operating torque, then `periods` periods of a 0.2–1.2 Hz multisine spanning 24–28 N m, the
paper's test), the carriage fixed (z = 0) or moving (a periodic 0.2/0.4/0.6 Hz multisine of
±20 mm, the "varying loading rates" test), and load-cell force, encoder angle and carriage
position with measurement noise.  The diagnosis sees only the written CSV and the nominal.

`MAGNITUDES` gives, per library mechanism, a reference magnitude well above the detection limit
and the carriage conditions under which the bench can reveal it at all (its first entry, a
rough small value, is kept for the unit tests).  The magnitude near the detection limit is
not a guess: `near_limit` scales the strong magnitude down, per carriage, to the smallest
value at which the evidence the diagnosis would expect from the noise-free contribution of
the effect (against the noise floor and the nominal's residual on a noisy null recording,
with the tool's own n_eff) reaches expected ΔBIC NEAR_LIMIT_DBIC (threshold 10) and an ideal
held-out z of NEAR_LIMIT_Z.  The ideal z is that of a matched filter on the held-out sum of
squares; the tool's block sign-flip test reaches about 2/3 of it, and p < 0.01 needs z ≈ 2.4,
so NEAR_LIMIT_Z = 4.5 puts the effect where the noise realisation decides whether it is found
(checked by the sweep: the near-limit detection rates it prints).
"""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field

import numpy as np

from rths_nodes.bench_io import BenchRecording, write_bench_recording_csv
from rths_nodes.diagnosis.families.actuator import (auto_substeps, mechanism_vector,
                                                    simulate_augmented)
from rths_nodes.diagnosis.selection import HELD_OUT_ALPHA, MAX_BLOCKS
from rths_nodes.motor_model import MotorCableParams
from rths_nodes.sysid.bench import smoothstep

logger = logging.getLogger(__name__)

DT = 1e-3              # sample interval [s]
PERIOD = 5.0           # multisine period [s] (0.2 Hz resolution)
RAMP = 3.0             # ramp-in from zero torque [s]
TAU_MEAN = 26.0        # operating torque [N m]
TAU_SPAN = 2.0         # multisine peak deviation [N m] (24–28 N m)
Z_AMPLITUDE = 0.02     # carriage peak displacement, moving carriage [m]
NOISE = {'f_out': 0.5, 'theta': 2e-6, 'z': 1e-6}   # [N], [rad], [m] standard deviations
TRUTH_SUBSTEPS = 8
NEAR_LIMIT_DBIC = 16.0  # expected ΔBIC of a near-limit effect (acceptance needs > 10)
NEAR_LIMIT_Z = 4.5      # ideal held-out z; the block sign-flip test reaches about 2/3 of it
# Mechanisms the tool needs more of than the ideal detector (set from the pilot sweep, where
# they were found in 0/6 cases at NEAR_LIMIT_Z): Stribeck friction this small is taken for
# Coulomb friction (on the fixed carriage all speeds are below v_s); viscous and quadratic
# friction, which act through θ̇ only on the moving carriage, are taken for Coulomb friction
# when this small (viscous friction: found 0/3 at 1.4, 3/3 at 2.0, 2/3 at 1.7).
# A shallow input clip acts on one or two blocks of the single held-out period, too few for a
# block sign-flip test at 1 %; its near-limit depth is therefore measured below each
# recording's own `clip_reference`, so that every seed has CLIP_BLOCKS blocks clipped.
NEAR_LIMIT_Z_FACTOR = {'stribeck_friction': 3.0, 'viscous_friction': 1.7,
                       'quadratic_friction': 1.4, 'input_saturation': 2.0}
# held-out blocks a near-limit input clip touches: the fewest with which the block sign-flip
# test can reach p < HELD_OUT_ALPHA (two held-out series, f_out and θ, so k clipped blocks
# give 2k changed block differences and p ≥ 2^-2k; 0.01 needs k ≥ 4)
CLIP_BLOCKS = int(np.ceil(np.log2(1.0 / HELD_OUT_ALPHA) / 2))
CALIBRATION_SEED = 999  # seed of the noisy null recording `expected_evidence` calibrates on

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
    moved: dict = field(default_factory=dict)      # Table-1 parameter → factor on its value
    # outside the library: an even distortion of the delivered torque about the operating
    # point, τ + curvature·min((τ − TAU_MEAN)², TAU_SPAN²) for the command τ [1/(N m)]
    torque_curvature: float = 0.0
    period: float = PERIOD                         # multisine period [s] (lines at k/period)


def excitation(periods: int, rng: np.random.Generator, moving: bool, period: float = PERIOD):
    """Torque command [N m] and true carriage position [m] at DT; the multisine lines are the
    first six harmonics of `period` [s] (0.2–1.2 Hz at the default), the carriage's the first
    three."""
    n_ramp = int(round(RAMP / DT))
    n_per = int(round(period / DT))
    t = np.arange(n_per) * DT
    lines = np.arange(1, 7)          # harmonics 1…6 (0.2 … 1.2 Hz at 5 s)
    phases = rng.uniform(0, 2 * np.pi, lines.size)
    ms = np.sum(np.sin(2 * np.pi * lines[:, None] * t / period + phases[:, None]), axis=0)
    ms = ms / np.max(np.abs(ms)) * TAU_SPAN
    first = ms[0]
    ramp = np.linspace(0.0, TAU_MEAN + first, n_ramp, endpoint=False)
    tau = np.concatenate([ramp, np.tile(TAU_MEAN + ms, periods)])
    if moving:
        zl = np.arange(1, 4)
        zp = rng.uniform(0, 2 * np.pi, zl.size)
        tt = (np.arange(n_ramp + periods * n_per) - n_ramp) * DT
        zs = np.sum(np.sin(2 * np.pi * zl[:, None] * tt / period + zp[:, None]), axis=0)
        zs = zs / np.max(np.abs(zs[n_ramp:])) * Z_AMPLITUDE
        # carriage eased from rest onto the periodic motion during the ramp (smoothstep)
        z = zs * smoothstep(np.arange(tt.size) / n_ramp)
    else:
        z = np.zeros_like(tau)
    return tau, z


def clip_reference(seed: int, moving: bool = False, periods: int = 3) -> float:
    """Torque [N m] below which a clip touches CLIP_BLOCKS blocks of the held-out (last)
    period of the recording of this seed: the CLIP_BLOCKS-th highest block peak, with the
    tool's block length (n // MAX_BLOCKS samples).  The multisine's positive peak differs
    between seeds (it is normalised on its largest |excursion|, which may be negative), and a
    clip that touches fewer blocks cannot pass the block sign-flip test: with k blocks
    changed per series, p ≥ 2^-2k."""
    tau, _ = excitation(periods, np.random.default_rng(seed), moving)
    n_per = int(round(PERIOD / DT))
    block = n_per // MAX_BLOCKS
    held_out = tau[-n_per:][:MAX_BLOCKS * block].reshape(MAX_BLOCKS, block)
    return float(np.sort(held_out.max(axis=1))[::-1][CLIP_BLOCKS - 1])


def generate(case: Case, params: MotorCableParams | None = None) -> BenchRecording:
    """Simulate the truth plant for `case` and return the noisy bench recording.  `params`
    default to Table 1 with `case.moved` applied; the recording holds the commanded torque."""
    if params is None:
        table1 = MotorCableParams()
        params = MotorCableParams(**{f: getattr(table1, f) * case.moved.get(f, 1.0)
                                     for f in table1.__dataclass_fields__})
    rng = np.random.default_rng(case.seed)
    tau, z = excitation(case.periods, rng, case.moving, case.period)
    z_dot = np.gradient(z, DT)
    theta0 = -z[0] / params.pulley_radius      # line just taut at zero torque
    delivered = tau + case.torque_curvature * np.minimum((tau - TAU_MEAN) ** 2, TAU_SPAN ** 2)
    p, m = params.as_array(), mechanism_vector(case.hidden)
    substeps = max(TRUTH_SUBSTEPS, 2 * auto_substeps(p, m, DT, z_dot, case.moving))
    theta, _, f_out, _ = simulate_augmented(delivered, z, z_dot, DT, substeps, p, m,
                                            float(theta0), 0.0, True)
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


def cases(family=None, mechanisms=None, near_seeds=(0, 1, 2), strong_seeds=(0,),
          carriages=('fixed', 'moving'), nulls: int = 5, pairs=None) -> list[Case]:
    """The sweep: each mechanism near its detection limit (`near_limit`, needs the nominal
    `family`; several seeds: there noise decides) and well above it (fewer seeds: there
    detection does not depend on the noise realisation), on every carriage that reveals it;
    null cases; two-effect combinations at the strong magnitudes."""
    out = []
    for mech in mechanisms or MAGNITUDES:
        _, strong, where = MAGNITUDES[mech]
        for carriage in carriages:
            if carriage not in where:
                continue
            if near_seeds:
                moving = carriage == 'moving'
                s = near_limit_strength(family, mech, moving)
                for seed in near_seeds:
                    near = _scaled(mech, s, clip_reference(seed, moving))
                    out.append(Case(f'{mech}-near-{carriage}-s{seed}', {mech: near},
                                    moving, seed))
            for seed in strong_seeds:
                out.append(Case(f'{mech}-strong-{carriage}-s{seed}', {mech: strong},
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


def _scaled(mech: str, s: float, peak: float | None = None) -> dict:
    """The strong magnitude of `mech` scaled by s ∈ (0, 1] (s = 1: the strong magnitude).
    Input saturation: the clip depth below the nominal peak TAU_MEAN + TAU_SPAN, scaled by s,
    is taken below `peak` (the recording's `clip_reference`) when given."""
    strong = MAGNITUDES[mech][1]
    if mech == 'stribeck_friction':
        return {'tau_s': strong['tau_s'] * s, 'v_s': strong['v_s']}
    if mech == 'cable_viscoelastic':
        return {'k2': strong['k2'] * s, 'tau_v': strong['tau_v']}
    if mech == 'input_saturation':
        nominal_peak = TAU_MEAN + TAU_SPAN
        peak = nominal_peak if peak is None else peak
        return {'tau_max': peak - (nominal_peak - strong['tau_max']) * s}
    return {k: v * s for k, v in strong.items()}


def expected_evidence(family, mech: str, moving: bool, s: float, _cache={}):
    """(expected ΔBIC, expected held-out z) the diagnosis would see for `mech` at strength s
    on a single recording: the effect's noise-free contribution, as a sum of squares over the
    noise floor, on the estimation and validation parts of a noisy null recording; ΔBIC
    against the nominal's residual there with the tool's n_eff; z = Σc²/(2·√Σc²) of the
    held-out mean-square difference (white noise)."""
    import tempfile
    from rths_nodes.diagnosis import selection
    key = (id(family), moving)
    if key not in _cache:
        with tempfile.TemporaryDirectory() as tmp:
            ds = family.load(write_case(Case('calibration-null', {}, moving,
                                             CALIBRATION_SEED), tmp))
        split = selection.split_data(family, [ds], None)
        res = selection.normalised_residuals(family, split.estimation, split, family.nominal, {})
        rss = float(sum(v @ v for v in res.values()))
        n = sum(v.size for v in res.values())
        tau = float(np.mean([split.tau[k] for k in res]))
        base = {d.name: family.predict(d, family.nominal, {}).outputs
                for d in split.estimation + split.validation}
        _cache[key] = (split, rss, n / tau, base, clip_reference(CALIBRATION_SEED, moving))
    split, rss, n_eff, base, peak = _cache[key]
    gain = {'est': 0.0, 'val': 0.0}
    for part, datasets in (('est', split.estimation), ('val', split.validation)):
        for d in datasets:
            pred = family.predict(d, family.nominal, {mech: _scaled(mech, s, peak)}).outputs
            for out in d.measured:
                c = (pred[out] - base[d.name][out]) / split.sigma[(d.name, out)]
                gain[part] += float(c @ c)
    k = len(MAGNITUDES[mech][1])
    dbic = float(n_eff * np.log((rss + gain['est']) / rss) - k * np.log(n_eff))
    return dbic, 0.5 * float(np.sqrt(gain['val']))


def near_limit(family, mech: str, moving: bool, dbic: float = NEAR_LIMIT_DBIC,
               z: float | None = None, seed: int | None = None) -> dict:
    """Smallest magnitude of `mech` whose expected evidence reaches both targets (see
    `near_limit_strength`); for input saturation the clip sits that depth below the
    `clip_reference` of the recording of `seed` (below the nominal peak if None)."""
    s = near_limit_strength(family, mech, moving, dbic, z)
    return _scaled(mech, s, None if seed is None else clip_reference(seed, moving))


def near_limit_strength(family, mech: str, moving: bool, dbic: float = NEAR_LIMIT_DBIC,
                        z: float | None = None) -> float:
    """Smallest strength s of `mech` (`_scaled`; bisection on log s) whose expected evidence
    reaches both targets: ΔBIC ≥ `dbic` and held-out z ≥ `z` (default NEAR_LIMIT_Z times
    NEAR_LIMIT_Z_FACTOR of the mechanism)."""
    if z is None:
        z = NEAR_LIMIT_Z * NEAR_LIMIT_Z_FACTOR.get(mech, 1.0)
    def enough(strength):
        e = expected_evidence(family, mech, moving, strength)
        return e[0] >= dbic and e[1] >= z
    if not enough(1.0):
        return 1.0
    lo, hi = -5.0, 0.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if enough(10 ** mid):
            hi = mid
        else:
            lo = mid
    return 10 ** hi
