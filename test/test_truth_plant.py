"""The independent truth plant (rths_nodes/validation/truth_plant.py): checked against scipy,
analytic solutions and the project's exact kernel where both are exact; then a null and a
strong effect from it diagnosed blind."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete, dlsim

from rths_nodes.validation import truth_plant as tp

ROOT = os.path.join(os.path.dirname(__file__), '..')
QUIET = dict(load_cell_noise=0.0, encoder_counts=None, carriage_noise=0.0)


def _linear_plant(**hidden):
    params = dict(tp.TABLE1, coulomb_friction=0.0)
    return tp.Plant(params, hidden)


def test_linear_part_matches_scipy_zero_order_hold():
    """Fixed carriage, no friction: θ equals scipy's exact ZOH discretisation of Eq. 3."""
    plant = _linear_plant()
    run = tp.BenchRun(seed=4, record_ramp=True, **QUIET)
    tau, amp, freq, phase, _ = tp.excitation(run)
    theta, _, force, _ = tp.simulate(tau, tp.DT, tp.substeps_for(plant, tp.DT), plant.vector(),
                                     amp, freq, phase, 0.0, 0.0)
    p = tp.TABLE1
    r = p['pulley_radius']
    k = r * r * p['cable_stiffness'] + r * p['motor_stiffness']
    a = np.array([[0.0, 1.0], [-k / p['inertia'], -p['viscous_damping'] / p['inertia']]])
    b = np.array([[0.0], [1.0 / p['inertia']]])
    sysd = cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), tp.DT, method='zoh')
    _, y, _ = dlsim(sysd[:4] + (tp.DT,), tau[:, None])
    assert np.max(np.abs(theta - y[:, 0])) < 1e-6 * np.max(np.abs(y[:, 0]))
    assert np.allclose(force, p['cable_stiffness'] * r * theta, rtol=0, atol=1e-9)


def test_moving_carriage_with_linear_mechanisms_matches_solve_ivp():
    """Moving carriage, cable damping and a Maxwell arm (all linear): the RK4 substeps agree
    with scipy's adaptive DOP853 on the same continuous equations."""
    c, k2, tv = 20000.0, 80000.0, 0.5
    plant = _linear_plant(cable_damping={'coefficient': c},
                          cable_viscoelastic={'k2': k2, 'tau_v': tv})
    run = tp.BenchRun(seed=2, moving=True, record_ramp=True, **QUIET)
    tau, amp, freq, phase, _ = tp.excitation(run)
    n = 1500
    tau = tau[:n]
    theta, _, force, _ = tp.simulate(tau, tp.DT, tp.substeps_for(plant, tp.DT, 1.0),
                                     plant.vector(), amp, freq, phase, tp.RAMP, 0.0)
    p = tp.TABLE1
    r, kc, km, inertia, b = (p['pulley_radius'], p['cable_stiffness'], p['motor_stiffness'],
                             p['inertia'], p['viscous_damping'])

    def carriage(t):
        s = min(t / tp.RAMP, 1.0)
        g, dg = s ** 3 * (10 - 15 * s + 6 * s * s), 30 * s * s * (1 - s) ** 2 / tp.RAMP
        zs = np.sum(amp * np.sin(2 * np.pi * freq * t + phase))
        zd = np.sum(amp * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t + phase))
        return g * zs, g * zd + dg * zs

    def rhs(t, x, u):
        z, zd = carriage(t)
        e = z + r * x[0]
        f = kc * e + c * (zd + r * x[1]) + k2 * (e - x[2])
        return [x[1], (u - r * f - r * km * x[0] - b * x[1]) / inertia, (e - x[2]) / tv]

    x = np.array([0.0, 0.0, 0.0])
    ref = np.empty(n)
    for i in range(n):                    # the torque is held over each sample
        ref[i] = x[0]
        sol = solve_ivp(rhs, (i * tp.DT, (i + 1) * tp.DT), x, method='DOP853', rtol=1e-11,
                        atol=1e-14, args=(tau[i],))
        x = sol.y[:, -1]
    assert np.max(np.abs(theta - ref)) < 1e-5 * np.max(np.abs(ref))
    assert force[0] == 0.0 and np.max(force) > 100.0


def test_set_valued_friction_first_stop_and_stick_band_analytic():
    """A torque step from rest: until the first stop θ follows the closed-form response of the
    underdamped drum with the constant friction τ_c opposing; afterwards the drum comes to
    rest exactly (θ̇ = 0) with the static torque inside the stick band ±τ_c."""
    p = dict(tp.TABLE1, viscous_damping=2.0)          # lightly damped: it overshoots
    plant = tp.Plant(p)
    r = p['pulley_radius']
    k = r * r * p['cable_stiffness'] + r * p['motor_stiffness']
    tau_step, tc, inertia = 5.0, p['coulomb_friction'], p['inertia']
    n = 400
    tau = np.full(n, tau_step)
    theta, omega, _, _ = tp.simulate(tau, tp.DT, 40, plant.vector(), np.zeros(0), np.zeros(0),
                                     np.zeros(0), 0.0, 0.0)
    wn = math.sqrt(k / inertia)
    zeta = p['viscous_damping'] / (2 * math.sqrt(k * inertia))
    wd = wn * math.sqrt(1 - zeta ** 2)
    t = np.arange(n) * tp.DT
    first_stop = math.pi / wd
    before = t < first_stop - 2 * tp.DT
    eq = (tau_step - tc) / k
    exact = eq * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))
    assert np.max(np.abs(theta[before] - exact[before])) < 1e-6 * eq
    assert omega[-1] == 0.0 and theta[-1] == theta[-2]
    assert abs(tau_step - k * theta[-1]) <= tc * (1 + 1e-9)


def test_agrees_with_the_project_kernel_where_both_are_exact():
    """Nominal plant, fixed carriage, set-valued friction with stick: the independent RK4 with
    located events and the project's exact-ZOH kernel give the same force (to 1 mN)."""
    from rths_nodes import motor_model
    run = tp.BenchRun(seed=5, record_ramp=True, **QUIET)
    tau, amp, freq, phase, _ = tp.excitation(run)
    plant = tp.Plant()
    _, omega, force, _ = tp.simulate(tau, tp.DT, 8, plant.vector(), amp, freq, phase, 0.0, 0.0)
    _, _, f_ref = motor_model.simulate(tau, np.zeros_like(tau), tp.DT, 64,
                                       motor_model.MotorCableParams().as_array(), 0.0, 0.0)
    assert np.mean(omega == 0.0) > 0.01               # it does stick, at reversals
    assert np.max(np.abs(force - f_ref)) < 1e-3


def _family_fit_at_truth(tmp_path, name, hidden, seed, moving):
    """Mean square of the actuator family's residual over each output's noise (load cell
    0.5 N; the encoder's quantisation step/√12) with the plant's own parameters and
    mechanisms: how faithfully the family simulates a plant it did not generate."""
    from rths_nodes.diagnosis.families import load_model
    family = load_model(os.path.join(ROOT, 'config', 'actuator.yaml'))
    plant = tp.case_plant(hidden, seed)
    ds = family.load(tp.write(name, plant, tp.BenchRun(seed=seed, moving=moving, periods=1),
                              str(tmp_path)))
    nominal = dict(family.nominal, **{k: v for k, v in plant.params.items()
                                      if k in family.nominal})
    pred = family.predict(ds, nominal, hidden)
    noise = {'f_out': tp.LOAD_CELL_NOISE,
             'theta': 2 * np.pi / tp.ENCODER_COUNTS / np.sqrt(12.0)}
    return {o: float(np.mean(((ds.measured[o] - pred.outputs[o]) / noise[o]) ** 2))
            for o in noise}


def test_family_follows_the_carriage_between_samples(tmp_path):
    """The bench's carriage moves on within a sample: holding z over it lagged the line by
    dt/2 and left the family's load-cell residual at 116× the noise variance on this plant
    (a moving-carriage null with its own parameters); interpolated to each substep's
    midpoint, it is at the noise."""
    ms = _family_fit_at_truth(tmp_path, 'null-moving', {}, 100, True)
    assert ms['f_out'] < 1.1


def test_family_resolves_the_stribeck_breakaway(tmp_path):
    """A Stribeck drop (τ_s 0.5 N m, v_s 5 mrad/s): the substeps follow its steepest slope
    (11 here, not the set-valued law's 4).  Measured on this record: θ at 2.4× the
    quantisation variance (4 substeps: 7.6); still not at it, because a break-away inside a
    substep is not located (16, 32, 64 substeps: 1.8, 1.4, 1.3, first order in the substep)."""
    ms = _family_fit_at_truth(tmp_path, 'stribeck', {'stribeck_friction': {
        'tau_s': 0.5, 'v_s': 0.005}}, 0, False)
    assert ms['f_out'] < 1.1 and ms['theta'] < 3.5


@pytest.mark.parametrize('law', ['dahl', 'lugre'])
def test_presliding_laws_at_constant_speed(law):
    """Drum driven at a constant speed v (huge inertia): the Dahl friction torque rises as
    τ_c·(1 − exp(−σ_0·x/τ_c)) with the slip x; LuGre settles on the Stribeck level."""
    hidden = {'stribeck_friction': {'tau_s': 0.3, 'v_s': 0.01}} if law == 'lugre' else {}
    params = dict(tp.TABLE1, inertia=1e12, viscous_damping=0.0, cable_stiffness=0.0,
                  motor_stiffness=0.0)
    plant = tp.Plant(params, hidden, law)
    v = plant.vector()
    speed, h = 0.004, (1e-6 if law == 'dahl' else 1e-5)     # LuGre: 25 relaxation times
    state = np.array([0.0, speed, 0.0, 0.0])
    nothing = np.zeros(0)
    steps = 20000
    for i in range(steps):
        state = tp._rk4(state, i * h, h, 0.0, 0.0, v, nothing, nothing, nothing, 0.0)
    tc, s0 = tp.TABLE1['coulomb_friction'], tp.SIGMA0
    x = speed * steps * h
    if law == 'dahl':
        assert state[3] == pytest.approx(tc * (1 - math.exp(-s0 * x / tc)), rel=1e-6)
    else:
        level = tc + 0.3 * math.exp(-(speed / 0.01) ** 2)
        assert s0 * state[3] == pytest.approx(level, rel=1e-4)


def test_record_starts_settled_and_repeats_each_period():
    """The record starts after the ramp and one settling period: every recorded period is the
    same (noise-free, moving carriage, Maxwell arm of τ_v = 0.5 s), and it starts loaded."""
    plant = tp.case_plant({'cable_viscoelastic': {'k2': 80000.0, 'tau_v': 0.5}}, 3)
    rec = tp.generate('settled', plant, tp.BenchRun(seed=3, moving=True, **QUIET))
    n = int(round(tp.PERIOD / tp.DT))
    assert len(rec) == 3 * n and rec.f_out[0] > 100.0
    assert np.max(np.abs(rec.f_out[:n] - rec.f_out[2 * n:])) < 0.05        # [N]
    ramp = tp.generate('ramp', plant, tp.BenchRun(seed=3, moving=True, record_ramp=True,
                                                  **QUIET))
    assert ramp.f_out[0] == 0.0 and ramp.tau_in[0] == 0.0


def test_the_multisine_spans_the_band_it_is_given():
    """The standard bench's multisine has its six lines at 0.2–1.2 Hz; `top_line` extends
    it, every 0.2 Hz, to the experiment that tells a delay from damping (15 Hz: 75 lines),
    at the same peak torque deviation."""
    n = int(round(tp.PERIOD / tp.DT))
    for top, lines in ((1.2, 6), (15.0, 75)):
        tau, *_, start = tp.excitation(tp.BenchRun(seed=1, top_line=top))
        spectrum = np.abs(np.fft.rfft(tau[start:start + n] - tp.TAU_MEAN)) / n
        excited = np.flatnonzero(spectrum > 1e-6 * spectrum.max())
        assert excited.tolist() == list(range(1, lines + 1)), top
        assert np.max(np.abs(tau[start:] - tp.TAU_MEAN)) == pytest.approx(tp.TAU_SPAN)


def test_a_settled_record_gives_a_delay_the_torque_of_its_periods_end(tmp_path):
    """The plant ran a whole period before recording, so a 10 ms delay delivers, over the
    record's first 10 ms, the torque of the period's end: the family takes it from there
    (`delay_history`), and with the plant's own values its θ has over the first 25 samples
    the residual of the rest of the record; holding the first sample there instead (a record
    the family cannot tell is settled) leaves it several times that."""
    from rths_nodes.diagnosis.families import load_model
    family = load_model(os.path.join(ROOT, 'config', 'actuator.yaml'))
    plant = tp.case_plant({'time_delay': {'delay': 0.01}}, 1)
    path = tp.write('delay', plant, tp.BenchRun(seed=1, periods=2, top_line=15.0), tmp_path)
    ds = family.load(path)
    assert ds.info['settled_period'] == len(ds) // 2
    nominal = dict(family.nominal, **tp.moved_parameters(1))

    def start_over_rest(dataset):
        pred = family.predict(dataset, nominal, {'time_delay': {'delay': 0.01}})
        error = pred.outputs['theta'] - dataset.measured['theta']
        return np.sqrt(np.mean(error[:25] ** 2) / np.mean(error[25:] ** 2))
    assert start_over_rest(ds) < 1.5            # measured 1.04
    ds.info['settled_period'] = 0
    assert start_over_rest(ds) > 4.0            # measured 8.9


def test_moved_parameters_and_sensors():
    a, b = tp.moved_parameters(1), tp.moved_parameters(2)
    assert a == tp.moved_parameters(1) and a != b
    for name, nominal in tp.TABLE1.items():
        assert abs(a[name] / nominal - 1) <= 0.15
    assert a['pulley_radius'] == tp.TABLE1['pulley_radius']
    rec = tp.generate('q', tp.case_plant({}, 1), tp.BenchRun(seed=1))
    step = 2 * np.pi / tp.ENCODER_COUNTS
    assert np.allclose(rec.theta / step, np.round(rec.theta / step), atol=1e-6)
    assert 0.4 < np.std(np.diff(rec.f_out)) / np.sqrt(2) < 0.6      # 0.5 N load-cell noise


def test_bad_plant_refused():
    with pytest.raises(ValueError, match='friction law'):
        tp.Plant(law='viscous')
    with pytest.raises(ValueError, match='cannot hide'):
        tp.Plant(hidden={'backlash': {'width': 1.0}})
    with pytest.raises(ValueError, match='unknown parameter'):
        tp.Plant(hidden={'slack': {'delta': 1.0}})


# --- the diagnosis, blind, on the independent plant's recordings --------------------------
# Two 5 s periods on the fixed carriage (the last held out), Table-1 values moved ±15 %.
# Goals (issue 9): a null ends `adequate` with the moved values as parameter changes; a strong
# effect is named and modelled to the floor, also with the null read through the bare
# quantising encoder.

def _diagnose_independent(tmp_path, name, hidden, seed, jitter=2e-6, law='set_valued',
                          candidates=None):
    from rths_nodes.diagnosis.families import load_model
    from rths_nodes.diagnosis.selection import diagnose
    family = load_model(os.path.join(ROOT, 'config', 'actuator.yaml'))
    run = tp.BenchRun(seed=seed, periods=2, encoder_noise=jitter)
    path = tp.write(name, tp.case_plant(hidden, seed, law), run, str(tmp_path))
    r = diagnose(family, [family.load(path)], candidates=candidates)['report']
    ratio = r['final']['validation_rmse']['f_out'] / r['noise_floor_primary']
    print(f'\n{name}: verdict {r["verdict"]}, findings '
          f'{[f["mechanism"] for f in r["findings"]]}, held-out RMSE/floor {ratio:.2f}')
    return r, ratio


def test_independent_null_is_adequate(tmp_path):
    """θ with 2 µrad jitter before the 2^20-count quantisation."""
    r, ratio = _diagnose_independent(tmp_path, 'null-moved', {}, 101)
    assert r['verdict'] == 'adequate'
    assert [f['mechanism'] for f in r['findings']] == []
    assert ratio <= 1.1


def test_independent_strong_effect_is_named(tmp_path):
    r, ratio = _diagnose_independent(tmp_path, 'saturation', {'input_saturation':
                                                              {'tau_max': 27.0}}, 102)
    assert r['verdict'] == 'missing_physics'
    assert [f['mechanism'] for f in r['findings']] == ['input_saturation']
    assert ratio <= 1.1


# the friction laws of the library that have no static level above the sliding one, and the
# nominal terms they trade against, as a lab that suspects its winch's friction asks (`rths
# diagnose --candidates`); the Stribeck law, ranked below the baseline here at a bound of its
# speed (ΔBIC −19), cost 39 of the test's 89 s and has tests of its own; the whole library
# runs on the tanh law in scripts/concealed_effects_table.py (both carriages: named alone)
FRICTION_CANDIDATES = ['coulomb_friction', 'presliding_friction', 'regularised_friction',
                       'viscous_friction', 'quadratic_friction']


def test_independent_tanh_law_is_named(tmp_path):
    """A tanh friction law (v_ε = 2 mrad/s) with moved parameters, among the friction laws.
    The calibration takes it for an eightfold viscous damping with τ_c at its lower bound;
    the law is found only when the candidates are also screened with those two parameters back
    at the model file's values and re-fitted, a quadratic friction at its largest coefficient
    is not taken for it, and the tanh speed may go below 5 mrad/s (it once could not)."""
    r, ratio = _diagnose_independent(tmp_path, 'tanh', {}, 210, law='tanh',
                                     candidates=FRICTION_CANDIDATES)
    assert [f['mechanism'] for f in r['findings']] == ['regularised_friction']
    # the presliding law is its nearest rival (ΔBIC 60 316 against 23 868), not confusable
    ranking = [c['mechanism'] for c in r['findings'][0]['evidence']['ranking']]
    assert ranking[:2] == ['regularised_friction', 'presliding_friction'], ranking
    assert not r['findings'][0]['confusable_with']
    speed = r['findings'][0]['parameters']['speed']['value']
    assert abs(speed - 2e-3) < 0.2e-3
    assert ratio <= 1.1


@pytest.fixture(scope='module')
def quantised_null(tmp_path_factory):
    return _diagnose_independent(tmp_path_factory.mktemp('q'), 'null-quantised', {}, 103,
                                 jitter=0.0)


def test_bare_quantised_encoder_null_fits_to_the_floor(quantised_null):
    """The encoder's reading repeats exactly every period (no jitter): the floor of θ must
    not collapse (it once gave a floor of 1e-300 and a LinAlgError)."""
    assert quantised_null[1] <= 1.1


def test_bare_quantised_encoder_null_is_adequate(quantised_null):
    """Moved τ_c is re-estimated as a parameter (not a coulomb_friction mechanism), and θ at
    its quantisation floor is at the floor although a quantiser's error is not white."""
    r = quantised_null[0]
    assert r['verdict'] == 'adequate' and r['findings'] == []
