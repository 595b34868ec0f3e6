"""The fixed carriage read by an encoder, on recordings of the independent truth plant
(rths_nodes.validation.truth_plant: its own RK4 and set-valued friction, Table 1 moved by up
to ±15 %, 0.5 N load-cell noise, θ from a 2²⁰-count encoder with no noise above it).

With the carriage fixed, θ spans only about a hundred counts and dwells on one for most
samples, so its quantisation error keeps one value for hundreds of samples and repeats with
the periodic excitation.  Counting θ's samples as independent (τ_int = 1) let terms that follow
that error pattern through ΔBIC and the held-out test: the strong Coulomb step got
cable_viscoelastic, stribeck_friction and offset on top of a baseline already at its floor.
And a delay can be taken for ten times the inertia (the low-frequency expansion of e^(−sT)
is an added damping and inertia); a calibration that pushes the inertia to the edge of its
range has found no parameter error.

Measured (session 13): strong Coulomb step — findings 3 → 1 (the offset, 0.05 N); strong 10 ms
delay — the calibration put the inertia at 10× (the edge of its range), so it was held at the
model value; `time_delay` 10.8 ms named, no other term.  Session 14: which parameters are
re-estimated is decided with each series' own τ_int too, and the fixed carriage's θ then
leaves the inertia undetermined (relative standard error 29 % > 10 %): it is not
re-estimated; `time_delay` 10.8 ms, τ_c 0.439 ± 0.004 N m against the plant's 0.434, b
11.7 ± 56 against 18.8 (the delay and b share the low-frequency phase).  Session 15: θ(0) is
placed by the load cell too (0.334 → 0.011 counts from the plant's), and the Coulomb step's
offset is gone: no finding, `adequate`; the Maxwell arm, screened from the model file's τ_c as
well (calibrated 26 % up), is named alone.
"""
from __future__ import annotations

import os

import numpy as np
import pytest

from rths_nodes.diagnosis import calibration, locate, selection
from rths_nodes.diagnosis.families import actuator as actuator_family, load_model
from rths_nodes.diagnosis.mechanisms import ParameterSpec
from rths_nodes.diagnosis.selection import diagnose
from rths_nodes.validation import truth_plant as tp

STEP = 2 * np.pi / 2 ** 20        # encoder count [rad]
ACTUATOR = os.path.join(os.path.dirname(__file__), '..', 'config', 'actuator.yaml')


def _path(amplitude: float) -> np.ndarray:
    """θ [rad] that moves with a two-line multisine of `amplitude` counts and stands still
    wherever its speed would be below 0.8 of a thousandth of its largest (a sticking plant),
    15 000 samples."""
    t = np.arange(15_000) * 1e-3
    s = np.sin(2 * np.pi * 0.2 * t) + 0.3 * np.sin(2 * np.pi * 1.4 * t + 1.0)
    g = np.gradient(s)
    return amplitude * STEP * np.cumsum(np.maximum(np.abs(g) - 8e-4, 0) * np.sign(g)) \
        + 0.37 * STEP


@pytest.mark.parametrize('amplitude', [30, 100, 300])
def test_quantiser_error_correlation_follows_the_signal_path(amplitude):
    """τ_int of the floor of a quantised record, from the record alone, against τ_int of the
    quantisation error itself (known here: the unquantised path is), within a factor 2.5;
    a path sweeping many counts per sample has white error."""
    x = _path(amplitude)
    y = np.round(x / STEP) * STEP
    e = y - x
    truth = locate.integrated_autocorrelation(e - e.mean(), 4000)
    floor = locate.estimate_floor(y, None)
    assert floor.method.startswith('quantisation')
    assert truth > 5
    assert truth / 2.5 < floor.tau < truth * 2.5
    assert floor.acf[1] == pytest.approx(locate.autocorrelation(e, 2)[1], abs=0.1)
    fast = np.round(100 * _path(amplitude) / STEP) * STEP
    assert locate.quantisation_step(fast) == pytest.approx(STEP, rel=1e-6)
    assert locate.estimate_floor(fast, None).tau < 1.5


def test_range_edge_is_not_a_physical_bound():
    """A parameter at p₀·RANGE or p₀/RANGE is at the edge of its range; one at a physical
    bound (a friction at zero) or inside is not."""
    family = load_model(ACTUATOR)
    specs = calibration.specs(family, ['inertia', 'coulomb_friction'])
    i0 = family.nominal['inertia']
    values = dict(family.nominal, inertia=i0 * calibration.RANGE)
    assert calibration.range_edges(family, specs, values) == ['inertia']
    values['inertia'] = i0 / calibration.RANGE
    assert calibration.range_edges(family, specs, values) == ['inertia']
    values['inertia'] = 3 * i0
    assert calibration.range_edges(family, specs, values) == []
    physical = [ParameterSpec('coulomb_friction', 'N m', 0.0, 1.0)]
    assert calibration.range_edges(family, physical, dict(values, coulomb_friction=0.0)) == []


def test_a_long_run_on_one_count_weighs_as_a_capped_number_of_samples():
    cap = locate.DWELL_WEIGHT
    y = np.concatenate([np.zeros(4 * cap), np.arange(1, 31), np.full(cap, 31.0),
                        np.full(16 * cap, 32.0)])
    w = locate.dwell_weights(y * STEP)
    assert w[:4 * cap] == pytest.approx(0.5) and w[-16 * cap:] == pytest.approx(0.25)
    assert np.sum(w[:4 * cap] ** 2) == pytest.approx(cap)
    assert np.all(w[4 * cap:5 * cap + 30] == 1)   # moving, and a run of `cap` samples


class _Given:
    """A family whose model output is a given θ path."""

    def __init__(self, theta):
        self.theta = theta

    def predict(self, ds, nominal, mechanisms):
        from rths_nodes.diagnosis.families import Prediction
        return Prediction({'theta': self.theta}, {})


def test_estimation_residual_caps_a_dwell_and_keeps_held_out_as_measured():
    """A model 0.4 counts off everywhere: in a dwell of N > 400 samples its estimation
    residual is weighted √(400/N) (the run's quantisation error is one value), the sum of
    squares over the dwell that of 400 samples; moving samples, the Jacobian's residual and
    held-out samples as measured."""
    from rths_nodes.diagnosis.families import Dataset
    from rths_nodes.diagnosis.selection import normalised_residuals, split_data
    cap = locate.DWELL_WEIGHT
    count = np.concatenate([np.full(2 * cap, 5.0), np.arange(6, 110), np.full(3 * cap, 300.0)])
    n, moving = count.size, slice(2 * cap, 2 * cap + 104)
    y = np.concatenate([count, count]) * STEP
    ds = Dataset('enc', np.arange(y.size) * 1e-3, 1e-3, {'theta': y}, {'u': np.zeros(y.size)})
    split = split_data(_Given(None), [ds.slice(0, n, '[e]')], [ds.slice(n, 2 * n, '[v]')])
    sigma = split.sigma[('enc[e]', 'theta')]
    assert sigma == pytest.approx(STEP / np.sqrt(12))
    z = -0.4 * STEP / sigma
    est = normalised_residuals(_Given(y[:n] + 0.4 * STEP), split.estimation, split, {}, {})
    r = est[('enc[e]', 'theta')]
    assert np.sum(r[:2 * cap] ** 2) == pytest.approx(cap * z ** 2)
    assert r[moving] == pytest.approx(z)
    assert np.sum(r[moving.stop:] ** 2) == pytest.approx(cap * z ** 2)
    raw = normalised_residuals(_Given(y[:n] + 0.4 * STEP), split.estimation, split, {}, {},
                               dwell=False)
    assert raw[('enc[e]', 'theta')] == pytest.approx(z)
    val = normalised_residuals(_Given(y[n:] + 0.4 * STEP), split.validation, split, {}, {})
    assert val[('enc[v]', 'theta')] == pytest.approx(z)


def _report(tmp_path, name, hidden, seed=0, record_ramp=False):
    family = load_model(ACTUATOR)
    plant = tp.case_plant(hidden, seed=seed)
    path = tp.write(name, plant, tp.BenchRun(seed=seed, record_ramp=record_ramp),
                    str(tmp_path))
    return diagnose(family, [family.load(path)])['report']


def test_strong_coulomb_step_gets_no_term_that_follows_the_encoder(tmp_path):
    r = _report(tmp_path, 'coulomb', {'coulomb_friction': {'delta_tau_c': 0.3}})
    theta = next(v for k, v in r['noise_floor'].items() if k.endswith(':theta'))
    assert theta['method'].startswith('quantisation') and theta['tau_int'] > 20
    # no term at all: neither one that follows the encoder's error nor the `offset` that
    # bought back a start placed only to within a count (0.049 N before the load cell
    # placed it too); the step is the Coulomb level's change, the plant's total recovered
    assert [f['mechanism'] for f in r['findings']] == []
    change = {c['parameter']: c for c in r['parameter_changes']}['coulomb_friction']
    total = tp.moved_parameters(0)['coulomb_friction'] + 0.3
    assert change['estimate'] == pytest.approx(total, rel=0.05)
    assert r['verdict'] == 'adequate'


def test_load_cell_places_a_sticking_start_within_a_tenth_of_a_count(tmp_path):
    """The plant sticks for the record's first 3 s; the encoder reads one count there, a third
    of a count from the true θ(0).  With the load cell's first samples as well, the model
    starts within a tenth of a count, with the plant's own parameters."""
    hidden = {'coulomb_friction': {'delta_tau_c': 0.3}}
    plant = tp.case_plant(hidden, 0)
    run = tp.BenchRun(seed=0)
    tau, amp, freq, phase, start = tp.excitation(run)
    theta = tp.simulate(tau, tp.DT, tp.substeps_for(plant, tp.DT, 0.05), plant.vector(), amp,
                        freq, phase, 0.0, 0.0)[0]
    family = load_model(ACTUATOR)
    ds = family.load(tp.write('coulomb', plant, run, str(tmp_path)))
    assert ds.info['theta_step'] == pytest.approx(STEP, rel=1e-6)
    encoder_only = actuator_family.start_line(ds.measured['theta'], ds.dt)[0]
    assert abs(encoder_only - theta[start]) > 0.25 * STEP
    placed = []
    original = actuator_family.load_cell_start
    try:
        actuator_family.load_cell_start = lambda *a: placed.append(original(*a)) or placed[-1]
        family.simulate(ds, plant.params, hidden)
    finally:
        actuator_family.load_cell_start = original
    assert abs(placed[0] - theta[start]) < 0.1 * STEP


def test_a_start_that_slides_into_a_stick_is_placed_by_a_short_line(tmp_path):
    """The independent strong Stribeck step, seed 3: the drum slides for the record's first 9
    samples and sticks.  An 81-sample line put θ(0) 93 µrad (16 counts) off and the plant's
    own model stuck 18 µrad from the plant for 2.4 s; the parabola test sees the kink (and no
    smooth start: seed 0 at rest, seed 6 creeping), the line spans KINKED_WINDOWS and the
    model with the plant's parameters follows θ from the first samples on."""
    hidden = {'stribeck_friction': {'tau_s': 0.5, 'v_s': 0.005}}
    family = load_model(ACTUATOR)
    for seed, kinked in ((0, False), (6, False), (3, True)):
        plant = tp.case_plant(hidden, seed)
        ds = family.load(tp.write(f'stribeck-s{seed}', plant, tp.BenchRun(seed=seed),
                                  str(tmp_path)))
        theta = ds.measured['theta']
        assert actuator_family.kinked_start(theta, ds.info['theta_step']) is kinked, seed
    assert actuator_family.kinked_start(theta, 0.0) is False     # no encoder step: no test
    smooth = actuator_family.start_line(theta, ds.dt)
    short = actuator_family.start_line(theta, ds.dt, ds.info['theta_step'])
    assert smooth[2] > 21 and short[2] in actuator_family.KINKED_WINDOWS
    assert abs(smooth[0] - theta[0]) > 10 * STEP and abs(short[0] - theta[0]) < 2 * STEP
    first = slice(0, 2400)                      # until the reversal that re-synchronised it
    error = family.simulate(ds, plant.params, hidden).outputs['theta'][first] - theta[first]
    assert np.sqrt(np.mean(error ** 2)) < STEP / np.sqrt(12) * 1.5


def test_delay_is_named_not_taken_for_ten_times_the_inertia(tmp_path):
    r = _report(tmp_path, 'delay', {'time_delay': {'delay': 0.01}})
    # θ's rows count as correlated as its floor is: the fixed carriage hardly determines the
    # inertia, which is therefore not re-estimated, and cannot stand in for the delay
    inertia = r['baseline']['identifiability']['inertia']
    assert not inertia['identifiable'] and inertia['relative_standard_error'] > \
        calibration.RSE_MAX
    assert 'inertia' not in r['baseline']['calibrated']
    assert [f['mechanism'] for f in r['findings']] == ['time_delay']
    # the plant's values are within three of the standard errors reported (with θ's rows
    # counted as correlated, the Coulomb level's error is 0.004 N m, not 0.0001, which
    # excluded the plant's by 39 of them)
    plant = tp.moved_parameters(0)
    for entry in r['parameter_changes'] + r['re_estimated_unchanged']:
        if entry['parameter'] in ('inertia', 'coulomb_friction', 'viscous_damping'):
            assert abs(entry['estimate'] - plant[entry['parameter']]) < \
                3 * entry['standard_error'], entry
    delay = r['findings'][0]['parameters']['delay']['value']
    assert delay == pytest.approx(0.01, rel=0.15)
    assert r['verdict'] == 'missing_physics'
    assert max(r['final']['residual_over_floor'].values()) < 1.1


def test_maxwell_arm_is_screened_from_the_model_values_of_a_moderately_moved_level(tmp_path):
    """The calibration puts the Coulomb level 26 % above the model file's and so takes part
    of the arm's force; screened with it held there the arm lost to the baseline, and a
    stiffness hardening was taken first, the arm after it.  Screened from the file's τ_c too
    (moved by more than 10 %), the arm alone is named, near the plant's 80 kN/m and 0.5 s.
    The record starts in the periodic state it settled to, the arm stretched: started relaxed,
    the model's θ was 10× its floor over the first 0.25 s (seed 2), and held out θ was 1.13×
    (seed 0) and 1.55× (seed 2) its floor where the plant's own model leaves 1.00× and 1.09×;
    started where the load cell puts it between relaxed and a settled period's end
    (`arm_start`), 1.08× and 1.02×, k₂ 80.4 and 81.6 kN/m, τ_v 0.520 and 0.494 s.  Seed 2
    here, the one the relaxed start left furthest off (seed 0 ran here until session 24)."""
    r = _report(tmp_path, 'arm', {'cable_viscoelastic': {'k2': 8.0e4, 'tau_v': 0.5}}, 2)
    assert [f['mechanism'] for f in r['findings']] == ['cable_viscoelastic']
    arm = r['findings'][0]['parameters']
    assert arm['k2']['value'] == pytest.approx(8.0e4, rel=0.05)
    assert arm['tau_v']['value'] == pytest.approx(0.5, rel=0.05)
    final = r['final']['residual_over_floor']
    assert final['f_out'] < 1.1 and final['theta'] < 1.1
    assert r['floor_test']['outputs']['theta']['level']['passes']


def test_a_recorded_ramp_in_names_the_hardening_a_settled_record_cannot_tell_from_slack(
        tmp_path):
    """The independent strong hardening (k₃ 2·10¹⁰ N/m³, seed 0): on a record that starts
    settled it ties with slack (k₃e³ departs from a line by 0.014 N against 0.5 N of noise),
    and the report names the separating experiment, a ramp from zero tension.  Recorded with
    its 3 s ramp-in (`BenchRun(record_ramp=True)`), the screen with the Coulomb level held
    lowered the cost to 0.12× (θ) and left f_out a little worse (ΔBIC −34), so only Stribeck
    and the offset were re-fitted with the nominal free and a Stribeck term was taken
    (`unexplained`, θ 3.4× its floor).  The screen that lowers the cost most is re-fitted too
    (`_refitted`): the hardening alone, k₃ within 2 %, τ_c and k_cable within three standard
    errors of the plant's, both outputs at their floors."""
    r = _report(tmp_path, 'hardening-ramp', {'stiffness_hardening': {'k3': 2e10}},
                record_ramp=True)
    assert [f['mechanism'] for f in r['findings']] == ['stiffness_hardening']
    assert not r['findings'][0]['confusable_with']
    assert r['findings'][0]['parameters']['k3']['value'] == pytest.approx(2e10, rel=0.05)
    assert r['verdict'] == 'missing_physics'
    assert max(r['final']['residual_over_floor'].values()) < 1.1
    plant = tp.moved_parameters(0)
    changes = {c['parameter']: c for c in r['parameter_changes'] + r['re_estimated_unchanged']}
    for name in ('coulomb_friction', 'cable_stiffness'):
        assert abs(changes[name]['estimate'] - plant[name]) < 3 * changes[name]['standard_error']


def test_strong_stribeck_step_is_modelled_to_the_floor_with_its_breakaway_level(tmp_path):
    """The drum sticks for most of the record (τ_s 0.5 N m above τ_c, v_s 5 mrad/s).  With
    each sample of θ's dwells counted, the fit pulled b and τ_c to the positions the plant
    happened to stick at (b 33, θ held out 1.74× its floor: `unexplained`); with a dwell
    weighing at most as much as 400 samples (`split.dwell`) the term is modelled to the floor
    on both outputs (θ 0.79×), with the plant's breakaway level τ_c + τ_s and speed v_s, and
    b, τ_c and k_cable within three standard errors of the plant's (b 19.8 ± 1.2, τ_c
    0.410 ± 0.017, v_s 5.5 mrad/s; the plant 18.8, 0.434, 5.0)."""
    r = _report(tmp_path, 'stribeck', {'stribeck_friction': {'tau_s': 0.5, 'v_s': 0.005}})
    assert [f['mechanism'] for f in r['findings']] == ['stribeck_friction']
    assert r['verdict'] == 'missing_physics'
    assert max(r['final']['residual_over_floor'].values()) < 1.1
    final = r['final_model']
    term = final['mechanisms']['stribeck_friction']
    breakaway = final['nominal']['coulomb_friction'] + term['tau_s']
    assert breakaway == pytest.approx(tp.moved_parameters(0)['coulomb_friction'] + 0.5,
                                      rel=0.02)
    assert term['v_s'] == pytest.approx(0.005, rel=0.15)
    plant = tp.moved_parameters(0)
    checked = [e for e in r['parameter_changes'] + r['re_estimated_unchanged']
               if e['parameter'] in ('viscous_damping', 'coulomb_friction', 'cable_stiffness')]
    assert len(checked) == 3, checked
    for entry in checked:
        assert abs(entry['estimate'] - plant[entry['parameter']]) < \
            3 * entry['standard_error'], entry


def test_a_rejected_candidate_is_reported_with_its_best_fit(tmp_path):
    """Seed 1's strong 10 ms delay: the calibration gives b 3.8× the model's (the delay and b
    share the low-frequency phase) and the delay, worth ΔBIC 14 in the ranking, does not hold
    on the held-out data.  Its later fit from the model file's values ended far off (ΔBIC
    −7833, θ held out 440× worse), and the report gave that one as the rejected candidate's
    evidence; it gives the best fit's, with every fit tried listed, and marks the b change as
    a possible stand-in for it."""
    r = _report(tmp_path, 'delay', {'time_delay': {'delay': 0.01}}, seed=1)
    rejected = r['rejected'][0]
    ranked = {c['mechanism']: c['delta_bic'] for c in rejected['ranking']}
    assert rejected['delta_bic'] == ranked[rejected['mechanism']]
    assert rejected['fits_tried'][0]['delta_bic'] == rejected['delta_bic']
    assert rejected['delta_bic'] == max(f['delta_bic'] for f in rejected['fits_tried'])
    # b moved 3.8× while the delay was worth ΔBIC > 10: the change says it may be the delay
    b = {c['parameter']: c for c in r['parameter_changes']}['viscous_damping']
    assert b['estimate'] > 2 * b['nominal']
    assert [a['mechanism'] for a in b['may_stand_in_for']] == ['time_delay']
    assert 'delay' in b['may_stand_in_for'][0]['separating_experiment']
    assert all('may_stand_in_for' not in c for c in r['parameter_changes']
               if abs(c['relative_change']) <= selection.ABSORBED_MOVE)


def test_a_sticking_drum_has_its_damping_profiled_once_the_stribeck_term_determines_it(
        tmp_path):
    """The independent strong Stribeck step, seed 5 (the plant's b 22.7 N m s/rad, the model
    file's 20.03).  Without the term the data leave b undetermined, so it is not
    re-estimated; the joint fit of the term in the plant's basin (τ_s 0.48, v_s 5.9 mrad/s)
    then sticks the drum where b = 20.03 puts it, costs 16× the plant's own values and
    failed the held-out test (a wrong basin, τ_s 0.05, was accepted: `unexplained`, θ 10×
    its floor).  With the term in place b is determined (`_freeable`); profiled over ±35 %
    with the term's parameters searched at each point, then refined, the fit reaches the
    plant's cost and its breakaway level τ_c + τ_s."""
    hidden = {'stribeck_friction': {'tau_s': 0.5, 'v_s': 0.005}}
    family = load_model(ACTUATOR)
    plant = tp.case_plant(hidden, 5)
    ds = family.load(tp.write('stribeck-s5', plant, tp.BenchRun(seed=5), str(tmp_path)))
    split = selection.split_data(family, [ds], None)
    split.nominal_specs = calibration.specs(family, ['coulomb_friction', 'cable_stiffness'])
    nominal = dict(family.nominal, coulomb_friction=0.410, cable_stiffness=4.0099e5)
    joint = {'stribeck_friction': {'tau_s': 0.4849, 'v_s': 0.005937}}

    def cost(nom, mech):
        r = selection._stack(selection.normalised_residuals(family, split.estimation, split,
                                                            nom, mech))
        return float(r @ r)

    own = cost({k: plant.params[k] for k in family.nominal}, hidden)
    start = selection.Fit(nominal, joint, cost(nominal, joint), 0)
    assert start.cost > 5 * own
    assert 'viscous_damping' in selection._freeable(family, split, start, 'stribeck_friction')
    profiled = selection._profile(family, split, start, 'stribeck_friction')
    assert 'viscous_damping' in profiled.freed
    assert profiled.cost < 1.5 * own
    term = profiled.mechanisms['stribeck_friction']
    breakaway = profiled.nominal['coulomb_friction'] + term['tau_s']
    assert breakaway == pytest.approx(plant.params['coulomb_friction'] + 0.5, rel=0.02)
    assert term['v_s'] == pytest.approx(0.005, rel=0.15)
