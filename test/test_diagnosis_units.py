"""Unit tests of the diagnosis pieces: kernel, statistics, model files, CLI and report."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
import yaml
from scipy.signal import savgol_filter

from rths_nodes.cli import main as rths_main
from rths_nodes.diagnosis import locate
from rths_nodes.diagnosis.concealed import DT, Case, MAGNITUDES, NOISE, excitation, write_case
from rths_nodes.diagnosis.families import load_model
from rths_nodes.diagnosis.families.actuator import (Z_WINDOWS, arm_start, auto_substeps,
                                                    carriage_track, mechanism_vector,
                                                    settled_arm_stretch, settled_period,
                                                    simulate_augmented, start_line,
                                                    load_cell_start)
from rths_nodes.diagnosis.selection import _pattern_search, held_out_test
from rths_nodes.motor_model import MotorCableParams, simulate

ROOT = os.path.join(os.path.dirname(__file__), '..')
ACTUATOR = os.path.join(ROOT, 'config', 'actuator.yaml')


def test_augmented_kernel_without_mechanisms_is_eq3():
    p = MotorCableParams()
    t = np.arange(5000) * 1e-3
    tau = 26.0 + 2.0 * np.sin(2 * np.pi * 0.7 * t)
    z = 0.01 * np.sin(2 * np.pi * 0.3 * t)
    th0 = p.equilibrium_angle(tau[0] / p.pulley_radius, z[0])
    ref = simulate(tau, z, 1e-3, 4, p.as_array(), th0, 0.0)
    got = simulate_augmented(tau, z, np.gradient(z, 1e-3), 1e-3, 4, p.as_array(),
                             mechanism_vector({}), th0)
    np.testing.assert_array_equal(ref[0], got[0])
    np.testing.assert_array_equal(ref[2], got[2])


def test_a_delay_reaches_into_the_samples_given_before_the_record():
    """With `lead` samples of torque before the record, a delay of k samples delivers them
    at the record's first k samples: the same run as the input shifted by k, undelayed
    (the drum without friction, which would hold it through the first samples)."""
    p = MotorCableParams(coulomb_friction=0.0)
    t = np.arange(3000) * 1e-3
    tau = 26.0 + 2.0 * np.sin(2 * np.pi * 3.0 * t)
    z = np.zeros(2990)
    lead, k = 10, 7
    th0 = p.equilibrium_angle(tau[lead] / p.pulley_radius, 0.0)
    delayed = simulate_augmented(tau[:lead + 2990], z, z, 1e-3, 4, p.as_array(),
                                 mechanism_vector({'time_delay': {'delay': k * 1e-3}}), th0,
                                 lead=lead)
    shifted = simulate_augmented(tau[lead - k:lead - k + 2990], z, z, 1e-3, 4, p.as_array(),
                                 mechanism_vector({}), th0)
    np.testing.assert_allclose(delayed[2], shifted[2], rtol=0, atol=1e-9)
    held = simulate_augmented(tau[lead:lead + 2990], z, z, 1e-3, 4, p.as_array(),
                              mechanism_vector({'time_delay': {'delay': k * 1e-3}}), th0)
    assert np.max(np.abs(held[2] - shifted[2])) > 0.1       # [N]: the first sample held


@pytest.mark.parametrize('mech, params, check', [
    # quasi-static checks against hand calculations
    ('offset', {'f0': 2.5}, lambda f0, f1: np.allclose(f1 - f0, 2.5)),
    # after a rising ramp the motor sticks, friction τ_c = 0.401 N m holding: f = (τ − τ_c)/r
    ('input_saturation', {'tau_max': 26.5},
     lambda f0, f1: abs(f1[-1] - (26.5 - 0.401) / 0.1143) < 0.5 and
     abs(f0[-1] - (28.0 - 0.401) / 0.1143) < 0.5),
])
def test_mechanisms_static_effect(mech, params, check):
    p = MotorCableParams()
    tau = np.full(20000, 28.0)
    tau[:3000] = np.linspace(0, 28, 3000)
    z = np.zeros_like(tau)
    f0 = simulate_augmented(tau, z, z, 1e-3, 4, p.as_array(), mechanism_vector({}), 0.0)[2]
    f1 = simulate_augmented(tau, z, z, 1e-3, 4, p.as_array(), mechanism_vector({mech: params}),
                            0.0)[2]
    assert check(f0, f1)


def test_slack_delays_tension_by_the_slack_length():
    p = MotorCableParams()
    tau = np.linspace(0, 28, 3000)
    z = np.zeros_like(tau)
    th, _, f, _ = simulate_augmented(tau, z, z, 1e-3, 8, p.as_array(),
                                     mechanism_vector({'slack': {'length': 1e-3}}), 0.0)
    assert np.all(f[p.pulley_radius * th < 1e-3 - 1e-9] == 0.0)   # no tension while slack
    assert f[-1] > 200.0


def test_a_slack_capable_damped_line_never_pushes():
    """A tension-only line whose damping would push while it unloads fast (c·ė < −k·e) goes
    slack: the load cell reads no negative force (a line without slack does push)."""
    p = MotorCableParams()
    t = np.arange(4000) * 1e-3
    z = 0.02 * np.sin(2 * np.pi * 2.0 * t)
    z_dot = np.gradient(z, 1e-3)
    tau = np.full(t.size, 5.0)
    damping = {'cable_damping': {'coefficient': 20000.0}}
    th0 = p.equilibrium_angle(5.0 / p.pulley_radius, z[0])
    pushing = simulate_augmented(tau, z, z_dot, 1e-3, 16, p.as_array(),
                                 mechanism_vector(damping), th0, 0.0, True)[2]
    slack = simulate_augmented(tau, z, z_dot, 1e-3, 16, p.as_array(),
                               mechanism_vector({**damping, 'slack': {'length': 1e-7}}),
                               th0, 0.0, True)[2]
    assert pushing.min() < -100.0
    assert slack.min() >= 0.0 and slack.max() > 40.0


def test_a_slack_line_that_never_goes_slack_and_an_input_never_clipped_are_said_so(tmp_path):
    """On the settled bench the line stays taut (~220 N and more): a slack term of 34 µm, as
    the diagnosis fits a hidden hardening there, acts as a longer line, and the report must
    say that its regime was never entered; over the ramp-in from zero torque the same line
    does go slack, and a clip below the input's peak clips."""
    family = load_model(ACTUATOR)
    whole = family.load(write_case(Case('taut', {}, False, 3, periods=1, period=2.5),
                                   str(tmp_path)))
    ds = whole.slice(int(3.5 / DT), len(whole))        # after the ramp-in from zero torque
    nominal = dict(family.nominal)
    taut = family.regime_not_entered('slack', [ds], nominal, {'slack': {'length': 3.4e-5}})
    assert taut is not None and 'never goes slack' in taut and '0.034 mm longer' in taut
    # the record's ramp-in from zero torque unloads the line: a slack line is slack there
    assert family.regime_not_entered('slack', [whole], nominal,
                                     {'slack': {'length': 3.4e-5}}) is None
    peak = float(np.max(np.abs(ds.inputs['tau_in'])))
    assert 'never reaches the clip' in family.regime_not_entered(
        'input_saturation', [ds], nominal, {'input_saturation': {'tau_max': 1.01 * peak}})
    assert family.regime_not_entered('input_saturation', [ds], nominal,
                                     {'input_saturation': {'tau_max': 0.9 * peak}}) is None
    assert family.regime_not_entered('cable_damping', [ds], nominal,
                                     {'cable_damping': {'coefficient': 1e3}}) is None


@pytest.mark.parametrize('mech, moving, theta_bound', [
    # each was off by more than the bench's noise before (session 16, bench_kernel.py
    # --convergence): θ 3.3 σ, θ 8.1 σ, f 0.57 σ, θ 0.89 σ
    ('cable_viscoelastic', True, 0.2), ('stribeck_friction', False, 0.2),
    ('cable_damping', True, 0.2), ('stiffness_hardening', True, 0.2)])
def test_automatic_substeps_simulate_the_strong_mechanisms_to_a_fraction_of_the_noise(
        mech, moving, theta_bound):
    p = MotorCableParams()
    tau, z = excitation(3, np.random.default_rng(7), moving)
    z_dot = np.gradient(z, DT)
    m = mechanism_vector({mech: MAGNITUDES[mech][1]})
    theta0 = -z[0] / p.pulley_radius
    n = auto_substeps(p.as_array(), m, DT, z_dot, moving)
    got = simulate_augmented(tau, z, z_dot, DT, n, p.as_array(), m, theta0, 0.0, True)
    ref = simulate_augmented(tau, z, z_dot, DT, 512, p.as_array(), m, theta0, 0.0, True)
    assert np.sqrt(np.mean((got[2] - ref[2]) ** 2)) < 0.1 * NOISE['f_out']
    assert np.sqrt(np.mean((got[0] - ref[0]) ** 2)) < theta_bound * NOISE['theta']


@pytest.mark.parametrize('frequency', [0.6, 8.0])
def test_carriage_velocity_from_the_longest_window_the_motion_allows(frequency):
    """ż of a noisy carriage: a slow motion gets a long window and a far less noisy ż than
    the shortest window gives; a fast one keeps a short window (a long one would bend it)."""
    t = np.arange(15000) * 1e-3
    w = 2 * np.pi * frequency
    z_true, z_dot_true = 0.02 * np.sin(w * t), 0.02 * w * np.cos(w * t)
    z = z_true + 2e-6 * np.random.default_rng(3).standard_normal(t.size)
    _, z_dot, window = carriage_track(z, 1e-3)
    inner = slice(1000, -1000)

    def error(v):
        return np.sqrt(np.mean((v - z_dot_true)[inner] ** 2))
    shortest = savgol_filter(z, Z_WINDOWS[0], 3, deriv=1, delta=1e-3)
    if frequency < 1.0:
        assert window >= 161
        assert error(z_dot) < 0.25 * error(shortest)
    else:
        assert window <= 81
        assert error(z_dot) <= error(shortest) * 1.01


def test_detect_period_and_noise_floor():
    rng = np.random.default_rng(3)
    n = 1000
    per = np.sin(2 * np.pi * np.arange(n) / n) + 0.3 * np.sin(6 * np.pi * np.arange(n) / n)
    u = np.concatenate([np.linspace(0, 1, 700), np.tile(per, 3)])
    found = locate.detect_period(u)
    assert found is not None and found.length == n and found.periods == 3
    assert found.start == 700
    y = 100 * u + 0.5 * rng.standard_normal(u.size)
    sigma, method, _ = locate.noise_floor(y, found)
    assert abs(sigma - 0.5) < 0.05 and 'periods' in method
    sigma2, _, _ = locate.noise_floor(y, None)
    assert abs(sigma2 - 0.5) < 0.05
    assert locate.detect_period(rng.standard_normal(4000)) is None
    # a held input repeats at every lag and excites nothing: no period (HSM150's torque step)
    step = np.concatenate([np.full(300, 0.05), np.full(9700, 0.06)])
    assert locate.detect_period(step) is None
    assert locate.detect_period(np.concatenate([u, np.full(3000, u[-1])])) is None


@pytest.mark.parametrize('z_frequency', [0.5, 0.37])
def test_floor_counts_only_periods_where_the_carriage_repeats(z_frequency, tmp_path):
    """A driven carriage repeats with the torque only if its frequency is a multiple of the
    multisine's 0.1 Hz; at 0.37 Hz it does not, and the spread of the force between torque
    periods is the carriage's motion (76 N), not the load cell's 0.27 N noise.  The floor
    then comes from the spectrum; at 0.5 Hz from the periods after the carriage's ease-in."""
    from rths_nodes.bench_io import write_bench_recording_csv
    from rths_nodes.diagnosis.selection import _floors, periodicity
    from rths_nodes.sysid.bench import MultisineDesign, multisine_recordings
    rec = multisine_recordings(MotorCableParams(), 500.0, np.random.default_rng(3),
                               MultisineDesign(realizations=1, periods=3, f0=0.1),
                               z_amplitude=0.025, z_frequency=z_frequency)[0]
    write_bench_recording_csv(rec, tmp_path / 'driven.csv')
    ds = load_model(ACTUATOR).load(str(tmp_path / 'driven.csv'))
    torque_only = locate.detect_period(ds.inputs['tau_in'])
    assert torque_only is not None and torque_only.periods == 3
    floor = _floors(ds)['f_out']
    assert floor.sigma == pytest.approx(0.27, rel=0.05)
    if z_frequency == 0.5:
        assert periodicity(ds).start == torque_only.length and 'periods' in floor.method
    else:
        assert periodicity(ds) is None and 'spectrum' in floor.method
        wrong = locate.estimate_floor(ds.measured['f_out'], torque_only, ds.inputs['tau_in'])
        assert wrong.sigma > 100 * floor.sigma


def test_held_out_test_detects_improvement_only():
    rng = np.random.default_rng(0)
    noise = rng.standard_normal(20000)
    before = {('a', 'f'): noise + 0.2 * np.sin(np.arange(20000) / 50)}
    after = {('a', 'f'): noise}
    # the resolution of a Monte-Carlo permutation p is 1/(FLIPS + 1)
    assert held_out_test(before, after, 1.0)[1] < 1e-3
    assert held_out_test(after, before, 1.0)[1] > 0.5
    assert held_out_test(after, {('a', 'f'): noise + 0.0}, 1.0)[1] == 1.0


def test_pattern_search_finds_a_narrow_stepped_valley_that_least_squares_does_not():
    """The output-error cost of a stick–slip term: flat between events (steps 0.5 % wide in
    ln τ_s), a V-shaped valley at the plant's static level (1.5) and almost no slope in v_s
    above the speeds the record reaches.  Finite-difference least squares from a grid point
    at τ_s 1.0 sees no slope; the compass search moves to within 1 % of the valley."""
    from scipy.optimize import least_squares

    def resid(x):
        level = np.floor(abs(np.log(x[0] / 1.5)) * 200) / 200
        return np.array([np.sqrt(level), 0.01 * abs(np.log(x[1] / 0.3))])

    x0 = np.array([1.0, 0.2])
    lo, hi = np.array([0.0, 1e-4]), np.array([10.0, 1.0])
    sol = least_squares(resid, x0, bounds=(lo, hi), diff_step=1e-3, max_nfev=60)
    assert abs(sol.x[0] / 1.5 - 1) > 0.2
    cost, x = _pattern_search(lambda x: float(resid(x) @ resid(x)), float(resid(x0) @ resid(x0)),
                              x0, [0, 1], lo, hi)
    assert abs(x[0] / 1.5 - 1) < 0.01 and cost < 1e-4
    assert cost <= float(resid(x0) @ resid(x0))


def test_held_out_sign_flip_test_is_exact_and_robust_to_one_large_block():
    rng = np.random.default_rng(1)
    # an improvement everywhere, huge in one output and one block (a t-test loses it there)
    noise = rng.standard_normal(18000)
    gain = np.where(np.arange(18000) < 3000, 30.0, 0.5)
    before = {('v', 'f'): noise + 0.4 * np.sin(np.arange(18000) / 40),
              ('v', 'theta'): noise + gain * np.sin(np.arange(18000) / 300)}
    after = {('v', 'f'): noise, ('v', 'theta'): noise}
    stat, p = held_out_test(before, after, {('v', 'f'): 1.0, ('v', 'theta'): 100.0})
    assert stat > 0 and p < 1e-3
    # under H0 (two equally wrong models, correlated noise) the level is kept
    rejections = 0
    for seed in range(200):
        r = np.random.default_rng(100 + seed)
        n = np.convolve(r.standard_normal(6000), np.ones(5) / np.sqrt(5), 'same')
        c1 = 0.1 * np.sin(np.arange(6000) / 70.0 + r.uniform(0, 6))
        c2 = 0.1 * np.sin(np.arange(6000) / 90.0 + r.uniform(0, 6))
        rejections += held_out_test({('a', 'f'): n + c1}, {('a', 'f'): n + c2}, 5.0)[1] < 0.05
    assert rejections <= 20          # 5 % of 200 is 10; binomial 99.9 % bound ≈ 20


def test_model_file_errors_name_the_key(tmp_path):
    doc = yaml.safe_load(open(ACTUATOR))
    doc['actuator']['ros__parameters']['motor'].pop('inertia')
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match=r'bad\.yaml.*inertia'):
        load_model(bad)
    doc = yaml.safe_load(open(ACTUATOR))
    doc['actuator']['ros__parameters']['mechanisms'] = {'cable_damping': {'c': 1.0}}
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match=r"cable_damping.*'c'"):
        load_model(bad)
    bad.write_text('mechanical_1dof: {mass: 1.0, gain: 1.0, viscosity: 2.0}\n')
    with pytest.raises(ValueError, match='viscosity'):
        load_model(bad)
    bad.write_text('something_else: {}\n')
    with pytest.raises(ValueError, match='no model family'):
        load_model(bad)


def test_mechanical_1dof_reports_missing_signal(tmp_path):
    family = load_model(os.path.join(ROOT, 'rths_nodes', 'diagnosis', 'models', 'emps.yaml'))
    path = tmp_path / 'rec.csv'
    path.write_text('t,u\n0,1\n0.001,2\n')
    with pytest.raises(ValueError, match=r"rec\.csv.*'vir'"):
        family.load(str(path))


def test_cli_refuses_bad_recording_naming_row_and_column(tmp_path, capsys):
    path = tmp_path / 'bad.csv'
    path.write_text('t,tau_in,f_out\n0,1,8\n0.001,nan,8\n0.002,1,8\n')
    code = rths_main(['diagnose', str(path), '--model', ACTUATOR, '--out', str(tmp_path / 'o')])
    err = capsys.readouterr().err
    assert code == 2
    assert 'bad.csv' in err and 'row 3' in err and 'tau_in' in err


def test_cli_help_lists_the_candidates_once_and_every_option_has_help(capsys):
    from rths_nodes.diagnosis.mechanisms import LIBRARY
    with pytest.raises(SystemExit) as done:
        rths_main(['diagnose', '--help'])
    assert done.value.code == 0
    text = ' '.join(capsys.readouterr().out.split())     # argparse wraps lines
    for name in LIBRARY:
        assert text.count(name) == 1, name
    for option, words in (('--max-terms N', 'default 4'), ('--no-plots', 'no figures'),
                          ('-v, --verbose', 'default: warnings only'),
                          ('--force', 'not empty')):
        assert words in text.rsplit(f'{option} ', 1)[1][:200], option   # options section


@pytest.mark.parametrize('where', ['data', 'model', 'validate', 'out-file', 'out-not-empty'])
def test_cli_bad_path_is_one_line_naming_it_exit_2_nothing_written(tmp_path, capsys, where):
    good = tmp_path / 'rec.csv'
    good.write_text('t,tau_in,f_out\n0,1,8\n')
    out = tmp_path / 'out'
    args = {'data': [str(good)], 'model': ACTUATOR, 'validate': None, 'out': str(out)}
    bad = str(tmp_path / 'missing' / 'nothing.csv')
    if where == 'out-file':
        bad = str(good)
    elif where == 'out-not-empty':
        bad = str(tmp_path)
    args[{'out-file': 'out', 'out-not-empty': 'out'}.get(where, where)] = \
        [bad] if where in ('data', 'validate') else bad
    argv = ['diagnose', *args['data'], '--model', args['model'], '--out', args['out']]
    if args['validate']:
        argv += ['--validate', *args['validate']]
    before = sorted(p.name for p in tmp_path.iterdir())
    assert rths_main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and bad in err, err
    assert err.startswith('rths diagnose: ') and 'Traceback' not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before      # nothing written


def test_cli_cut_mcap_is_diagnosed_to_its_prefix_and_exits_1(tmp_path, capsys):
    from rths_nodes.bench_io import read_bench_recording, write_bench_recording_mcap
    from rths_nodes.diagnosis.concealed import generate
    from rths_nodes.recording.reader import EXIT_CUT_SHORT, TruncatedRecordingWarning
    rec = generate(Case('offset-cut', {'offset': MAGNITUDES['offset'][1]}, False, 5,
                        periods=3, period=2.5))
    whole = tmp_path / 'whole.mcap'
    write_bench_recording_mcap(rec, whole)
    data = whole.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(0.8 * len(data))])
    with pytest.warns(UserWarning):
        prefix = read_bench_recording(cut)
    assert 0.5 * len(rec) < len(prefix) < len(rec)
    out = tmp_path / 'out'
    with pytest.warns(TruncatedRecordingWarning) as caught:   # printed as one line outside
        code = rths_main(['diagnose', str(cut), '--model', ACTUATOR, '--out', str(out),
                          '--no-plots', '--candidates', 'offset'])
    captured = capsys.readouterr()
    assert code == EXIT_CUT_SHORT == 1, captured
    assert len(caught) == 1 and 'cut.mcap' in str(caught[0].message)
    report = json.loads((out / 'report.json').read_text())
    assert report['verdict'] in ('adequate', 'missing_physics', 'unexplained')
    assert 'Final held-out residual' in captured.out


def test_cli_end_to_end_and_improved_model_is_adequate(tmp_path, capsys, monkeypatch):
    hidden = {'offset': MAGNITUDES['offset'][1]}
    path = write_case(Case('offset-cli', hidden, False, 4, periods=3, period=2.5), str(tmp_path))
    out = tmp_path / 'out'
    monkeypatch.chdir(tmp_path)      # the model as the README writes it, from any directory
    assert rths_main(['diagnose', path, '--model', 'config/actuator.yaml', '--out',
                      str(out)]) == 0
    report = json.loads((out / 'report.json').read_text())
    for key in ('verdict', 'noise_floor', 'baseline', 'findings', 'final_model'):
        assert key in report
    assert set(report['baseline']) >= {'rmse', 'validation_rmse'}
    assert report['verdict'] == 'missing_physics'
    f = report['findings'][0]
    assert set(f) >= {'mechanism', 'located', 'evidence', 'parameters', 'validation_rmse_before',
                      'validation_rmse_after', 'confusable_with'}
    assert f['mechanism'] == 'offset'
    assert f['validation_rmse_after']['f_out'] < f['validation_rmse_before']['f_out']
    md = (out / 'report.md').read_text()
    assert 'offset' in md and os.path.exists(out / 'overlay_1_offset.png')
    f0 = f['parameters']['f0']          # the final model's value, with its standard error
    assert f0['final_value'] == report['final_model']['mechanisms']['offset']['f0']
    assert 0 < f0['standard_error'] < 0.1 * abs(f0['final_value'])
    assert f'f0 = {f0["final_value"]:.4g} ± {f0["standard_error"]:.2g} N' in md
    # the improved model is accepted by the tool, and nothing more is missing
    improved = load_model(out / 'model.yaml')
    assert improved.mechanisms['offset']['f0'] == pytest.approx(1.0, rel=0.1)
    out2 = tmp_path / 'out2'
    out2.mkdir()
    (out2 / 'earlier.txt').write_text('kept')
    args = ['diagnose', path, '--model', str(out / 'model.yaml'), '--out', str(out2),
            '--no-plots']
    assert rths_main(args) == 2                          # not empty: refused ...
    assert sorted(p.name for p in out2.iterdir()) == ['earlier.txt']
    assert rths_main(args + ['--force']) == 0            # ... unless forced
    assert (out2 / 'earlier.txt').read_text() == 'kept'
    assert json.loads((out2 / 'report.json').read_text())['verdict'] == 'adequate'
    # ... and by the actuator node: it layers over the run configuration and simulates it
    from rths_nodes.actuator import Actuator
    from rths_nodes.config import CONFIG_DIR, load_config
    config = load_config([CONFIG_DIR / 'default.yaml', out / 'model.yaml'],
                         overrides={'actuator': {'load_cell_noise': 0.0}})
    act = Actuator.from_config(config)
    assert act.mechanisms['offset']['f0'] == improved.mechanisms['offset']['f0']
    for k in range(500):
        reading = act.step(k, 230.0, [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    assert -reading.wrench[2] == pytest.approx(230.0 - act.mechanisms['offset']['f0'], abs=0.05)


def test_a_parameter_whose_model_output_is_not_finite_is_not_re_estimated():
    """A perturbed parameter that makes the simulation blow up (NaN in its Jacobian column,
    or entries whose JᵀJ overflows) is reported as not identifiable, and the others are
    judged without it (no RuntimeWarning)."""
    import warnings

    from rths_nodes.diagnosis.calibration import select
    rng = np.random.default_rng(0)
    J = rng.standard_normal((400, 3)) * 10.0
    J[5, 1] = np.nan
    J[7, 2] = 1e200                 # finite, but JᵀJ would overflow
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        chosen = select(J, np.zeros(400), ['a', 'b', 'c'], 1.0, [])
    assert chosen.chosen == ['a']
    assert 'no finite output' in chosen.table['b']['why']
    assert 'no finite output' in chosen.table['c']['why']


def test_load_cell_start_weighs_the_encoder_against_the_load_cell():
    """f_out = k·r·θ(0) + 0.5 N noise over 641 samples of a plant at rest (k·r = 38 kN/rad):
    the load cell alone places θ(0) to 0.5 µrad.  A quantised encoder's line (a count, 6 µrad,
    variance step²/12) gives way to it but stays within half a count; a fine one (2 µrad white
    noise over 641 samples, 0.08 µrad) is hardly moved."""
    kr, truth, step = 38216.0, 5.9042e-3, 2 * np.pi / 2 ** 20
    rng = np.random.default_rng(11)
    f = kr * truth + 0.5 * rng.standard_normal(641)

    def simulate_start(theta0):
        return np.full(641, kr * theta0)
    coarse = step * np.round(truth / step)
    placed = load_cell_start(f, simulate_start, coarse, step ** 2 / 12, step)
    assert abs(placed - truth) < 0.1 * step < abs(coarse - truth)
    # a load cell that disagrees by more than a count is held to the encoder's count
    far = load_cell_start(f + 3 * kr * step, simulate_start, coarse, step ** 2 / 12, step)
    assert far == pytest.approx(coarse + 0.5 * step, rel=1e-12)
    fine = truth + 1e-6
    moved = load_cell_start(f, simulate_start, fine, (2e-6) ** 2 / 641, 0.0)
    assert abs(moved - fine) < 0.05 * 1e-6


@pytest.mark.parametrize('tau_v', [0.05, 0.5, 20.0])
def test_a_settled_maxwell_arm_starts_where_the_sine_response_is(tau_v):
    """A line stretch E·sin ωt that has been going on for ever leaves the arm (ȧ = ė − a/τ_v)
    at its steady sinusoidal response, a(0) = E·ωτ_v/(1 + (ωτ_v)²) at t = 0 (the phasor
    jωτ_v/(1 + jωτ_v) of E); the arm's own recursion over one sampled period gives it."""
    dt, length, amplitude = 1e-3, 2500, 2.5e-5
    omega = 2 * np.pi * 3 / (length * dt)           # three cycles per period
    e = 6.6e-4 + amplitude * np.sin(omega * np.arange(length) * dt)
    wt = omega * tau_v
    assert settled_arm_stretch(e, dt, tau_v, length) == pytest.approx(
        amplitude * wt / (1 + wt * wt), rel=2e-3)


def test_a_record_starts_settled_only_when_its_excitation_repeats_from_the_first_sample():
    """The independent plant records once a whole period has run; the own generator records
    its ramp-in, and a carriage eased in repeats only from its second period."""
    t = np.arange(7500) * 1e-3
    multisine = np.sin(2 * np.pi * 2.0 * t) + 0.5 * np.sin(2 * np.pi * 5.2 * t + 1.0)
    still = np.zeros_like(t)
    assert settled_period(26.0 + multisine, still, False) == 2500
    ramp = np.minimum(t / 1.5, 1.0)
    assert settled_period(26.0 * ramp + multisine, still, False) == 0
    eased = np.minimum(t / 2.5, 1.0) * np.sin(2 * np.pi * 0.4 * t)
    assert settled_period(26.0 + multisine, 0.01 * eased, True) == 0


def test_the_load_cell_says_whether_the_arm_starts_relaxed_or_settled():
    """The input repeats from the first sample in both cases; a bench started at rest
    (`rths sysid bench`) has the arm relaxed, one recorded once settled has it where its
    period ends.  The arm's decaying force in the load cell's first samples tells which."""
    rng = np.random.default_rng(3)
    t = np.arange(2000) * 1e-3
    base = 230.0 + 3.0 * np.sin(2 * np.pi * 1.3 * t)

    def window(a):
        return base + 8.0e4 * a * np.exp(-t / 0.5)
    noise = 0.5 * rng.standard_normal(t.size)
    assert arm_start(base + noise, window, 1.2e-5) == pytest.approx(0.0, abs=0.05 * 1.2e-5)
    assert arm_start(window(1.2e-5) + noise, window, 1.2e-5) == pytest.approx(1.2e-5,
                                                                               rel=0.05)
    assert arm_start(window(0.5e-5) + noise, window, 1.2e-5) == pytest.approx(0.5e-5,
                                                                               rel=0.1)


def test_a_bench_started_at_rest_keeps_its_maxwell_arm_relaxed(tmp_path):
    """`rths sysid bench` runs its multisine from the first sample with the plant at rest:
    the plant's own model simulated by the family leaves the load cell's noise over the
    first second (started as if settled, the arm would push 1.3 N at first)."""
    from rths_nodes.bench_io import write_bench_recording_csv
    from rths_nodes.sysid import bench
    mechanisms = {'cable_viscoelastic': {'k2': 8.0e4, 'tau_v': 0.5}}
    sensors = bench.SensorOptions(encoder_counts=2 ** 20)
    rec = bench.multisine_recordings(MotorCableParams(), 1000.0, np.random.default_rng(1),
                                     mechanisms=mechanisms, sensors=sensors)[0]
    write_bench_recording_csv(rec, tmp_path / 'rest.csv')
    family = load_model(ACTUATOR)
    ds = family.load(str(tmp_path / 'rest.csv'))
    assert ds.info['settled_period'] > 0           # the input alone says "settled"
    f = family.simulate(ds, family.nominal, mechanisms).outputs['f_out']
    first = slice(0, 1000)
    assert np.sqrt(np.mean((ds.measured['f_out'][first] - f[first]) ** 2)) < \
        1.15 * sensors.force_noise


def test_the_kernel_starts_the_arm_stretched_by_what_it_is_given():
    """f_out at the first sample carries the arm's force k₂·a(0); the arm then relaxes."""
    p = MotorCableParams().as_array()
    m = mechanism_vector({'cable_viscoelastic': {'k2': 8.0e4, 'tau_v': 0.5}})
    tau, z = np.full(200, 26.0), np.zeros(200)
    relaxed = simulate_augmented(tau, z, z, 1e-3, 4, p, m, 6e-3)[2]
    stretched = simulate_augmented(tau, z, z, 1e-3, 4, p, m, 6e-3, 0.0, False, 1e-5)[2]
    assert stretched[0] - relaxed[0] == pytest.approx(8.0e4 * 1e-5, rel=1e-9)
    assert abs(stretched[-1] - relaxed[-1]) < 0.5 * abs(stretched[0] - relaxed[0])


def test_start_line_of_a_resting_plant_averages_the_rest_and_follows_a_moving_one():
    """A plant at rest for 0.4 s (2 µrad noise) is placed from hundreds of samples: over 200
    seeds the RMS start error is below half of the 21-sample line's; a plant that accelerates
    from the first sample keeps the 21-sample line (a longer one would bend off)."""
    rng = np.random.default_rng(4)
    dt, n = 1e-3, 2000
    t = np.arange(n) * dt
    rest = np.where(t < 0.4, 0.0, 0.05 * (t - 0.4) ** 2)
    moving = 0.02 * t + 2.0 * t ** 2
    err, short = [], []
    for _ in range(200):
        y = rest + 2e-6 * rng.standard_normal(n)
        err.append(start_line(y, dt)[0])
        short.append(np.polyfit(t[:21], y[:21], 1)[1])
    assert np.sqrt(np.mean(np.square(err))) < 0.5 * np.sqrt(np.mean(np.square(short)))
    y = moving + 2e-6 * rng.standard_normal(n)
    slope, icpt = np.polyfit(t[:21], y[:21], 1)
    assert start_line(y, dt)[:2] == pytest.approx((icpt, slope), rel=1e-9, abs=1e-12)


def test_report_says_a_parameter_was_re_estimated_once_a_term_determined_it():
    """The identifiability lines of report.md: a parameter freed by an accepted term reads as
    re-estimated with that term, and why it was not before; the others as before."""
    from rths_nodes.diagnosis.report import _parameter_lines
    r = {'baseline': {'identifiability': {
        'viscous_damping': {'identifiable': False, 'relative_standard_error': 0.377,
                            'why': 'relative standard error 37.7 % > 10 %',
                            're_estimated_with': 'stribeck_friction'},
        'inertia': {'identifiable': False, 'relative_standard_error': 0.29,
                    'why': 'relative standard error 29 % > 10 %'}}}}
    lines = _parameter_lines(r)
    assert ('- viscous_damping: re-estimated once stribeck_friction was in, which determines '
            'it (without it: relative standard error 37.7 % > 10 %)') in lines
    assert '- inertia: not re-estimated (relative standard error 29 % > 10 %)' in lines


def test_the_screen_that_lowers_the_cost_most_is_refitted_with_the_nominal_free():
    """The JOINT_REFITS best screens by ΔBIC are re-fitted, and the one that lowered the cost
    most when it went below COST_REFIT of the current model's: ΔBIC counts θ's correlated
    samples as few, so a term that halves the cost through θ can rank low on the evidence."""
    from rths_nodes.diagnosis.selection import COST_REFIT, JOINT_REFITS, Fit, _refitted
    assert JOINT_REFITS == 2

    def screen(**cost_bic):
        return {m: (bic, Fit({}, {}, cost, 1)) for m, (cost, bic) in cost_bic.items()}
    current = 100.0
    by_bic = screen(a=(90.0, 230.0), b=(99.0, -4.0), c=(12.0, -34.0), d=(100.0, -9.8))
    assert _refitted(by_bic, current) == ['a', 'b', 'c']
    near = screen(a=(90.0, 230.0), b=(99.0, -4.0), c=(COST_REFIT * current * 1.01, -34.0))
    assert _refitted(near, current) == ['a', 'b']
    among = screen(a=(10.0, 230.0), b=(99.0, -4.0), c=(12.0, -34.0))
    assert _refitted(among, current) == ['a', 'b']
    assert _refitted({}, current) == []


def test_covariances_hold_a_column_five_orders_smaller_than_the_others():
    """The Jacobian of a fixed-carriage record excited to 15 Hz: the cable stiffness, the
    motor stiffness and the pulley radius nearly collinear (correlations 0.989–0.997), their
    columns 3·10⁵, 7 and 6·10⁵.  JᵀJ's smallest singular value is then 2·10⁻¹⁷ of its
    largest, and the pseudo-inverse cut it: the motor stiffness got a relative standard
    error of 2·10⁻⁹ where its own column allows no better than 1/‖J_i‖ = 0.14 (and its
    estimate, 0.55 N/rad, was half the plant's).  `gram_inverse` scales the columns first:
    342, undetermined; and it is exact on orthogonal columns."""
    from rths_nodes.diagnosis.calibration import covariance
    from rths_nodes.small_linalg import gram_inverse
    from rths_nodes.sysid.greybox import covariance as greybox_covariance
    rng = np.random.default_rng(4)
    q, _ = np.linalg.qr(rng.standard_normal((20000, 4)))
    scales = np.array([3.1e5, 7.3, 6.2e5, 4.7e3])
    assert np.allclose(np.diag(gram_inverse(q * scales)) * scales ** 2, 1.0, rtol=1e-9)
    motor = 0.99 * q[:, 0] + np.sqrt(1 - 0.99 ** 2) * q[:, 1]
    radius = 0.5 * q[:, 0] + 0.5 * motor + 2e-4 * q[:, 2]
    J = np.column_stack([q[:, 0], motor, radius / np.linalg.norm(radius), q[:, 3]]) * scales
    assert np.sqrt(np.linalg.pinv(J.T @ J)[1, 1]) < 1e-8             # what it was
    bound = 1.0 / np.linalg.norm(J, axis=0)
    for C in (covariance(J, None, 1.0), covariance(J, None, np.ones(len(J))),
              greybox_covariance(J, np.ones(len(J)))):
        se = np.sqrt(np.diag(C))
        assert np.all(se >= bound)
        assert se[1] > 100


def test_a_fit_repeated_from_the_same_starts_is_looked_up_not_run_again(tmp_path):
    """`fit` keeps its starts' costs, least-squares runs and pattern searches in the split's
    memo by their exact inputs: the same candidate re-fitted (for each screen that found it)
    runs no model again, a new seed runs only its own path, and what a fit returns does not
    depend on what the memo held."""
    from rths_nodes.diagnosis import calibration
    from rths_nodes.diagnosis.selection import fit, split_data
    family = load_model(ACTUATOR)
    case = Case('memo', {'time_delay': {'delay': 0.01}}, False, 0, periods=3, period=1.0)
    ds = family.load(write_case(case, str(tmp_path)))
    runs = []
    predict = family.predict
    family.predict = lambda *a: runs.append(1) or predict(*a)

    def fitted(split, **kw):
        runs.clear()
        f = fit(family, split, family.nominal, {}, new='time_delay', max_nfev=6, **kw)
        return f, len(runs)

    def split_of():
        split = split_data(family, [ds], None)
        split.nominal_specs = calibration.specs(family, ['coulomb_friction'])
        return split
    split = split_of()
    first, ran = fitted(split)
    assert ran > 20 and any(k[0] == 'pattern' for k in split.memo)
    again, ran_again = fitted(split)
    assert ran_again == 0
    assert (again.cost, again.nominal, again.mechanisms, again.nfev) == \
        (first.cost, first.nominal, first.mechanisms, first.nfev)
    fresh, _ = fitted(split_of())
    assert (fresh.cost, fresh.mechanisms) == (first.cost, first.mechanisms)
    seeded, ran_seeded = fitted(split, seed=first)
    assert 0 < ran_seeded < ran
    assert seeded.cost <= first.cost
