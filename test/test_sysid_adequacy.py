"""`rths sysid fit` says when Eq. 3 is the wrong form: noise floor by two methods, residual ÷
floor, whiteness and input cross-correlation tests; on recordings of the independent truth
plant (rths_nodes.validation.truth_plant: its own RK4, set-valued friction, Table 1 moved by
up to ±15 %, encoder quantisation, load-cell noise 0.5 N)."""
import json
from dataclasses import replace

import numpy as np
import pytest
from scipy.signal import lfilter

from rths_nodes.cli import main
from rths_nodes.bench_io import BenchRecording
from rths_nodes.diagnosis.locate import Periodicity
from rths_nodes.sysid.adequacy import (LEVEL, cross_correlation, floor_from_periods,
                                       floor_from_smooth_fit, floor_from_spectrum, ljung_box)
from rths_nodes.sysid.periods import periodic_part
from rths_nodes.validation import truth_plant as tp
from scipy.stats import chi2

SIGMA = 0.3


def periodic_record(seed=0, periods=4, n_per=2000, dt=1e-3):
    """A 3-line multisine (0.5–1.5 Hz) repeated `periods` times plus white noise SIGMA."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_per) * dt
    one = sum(np.sin(2 * np.pi * k * t / (n_per * dt) + rng.uniform(0, 6)) for k in (1, 2, 3))
    u = np.tile(one, periods)
    return u, 50.0 * u + SIGMA * rng.standard_normal(u.size), n_per


def test_each_floor_method_finds_the_noise_beside_the_signal():
    u, y, n_per = periodic_record()

    def bench(tau):
        return BenchRecording('periodic', np.arange(u.size) * 1e-3, tau, y)
    assert periodic_part(bench(u), 0) == Periodicity(0, n_per, 4)
    assert periodic_part(bench(u), 1) == Periodicity(n_per, n_per, 3)   # whole periods only
    assert periodic_part(bench(u + 1e-3 * np.random.default_rng(1).standard_normal(u.size)),
                         0) is None                          # not an exact repeat
    for value in (floor_from_periods(y, Periodicity(0, n_per, 4)), floor_from_spectrum(y, 1e-3),
                  floor_from_smooth_fit(y)):
        assert value == pytest.approx(SIGMA, rel=0.05)


def test_repeated_periods_floor_skips_the_periods_where_the_carriage_is_eased_in():
    """A driven-carriage bench eases its carriage in over the first period: the periods' floor
    counts only those in which torque and carriage both repeat (0.27 N load cell; with the
    first period in, the spread reads 15 N here)."""
    from rths_nodes.motor_model import MotorCableParams
    from rths_nodes.sysid.adequacy import noise_floor
    from rths_nodes.sysid.bench import MultisineDesign, SensorOptions, multisine_recordings
    rec = multisine_recordings(MotorCableParams(), 500.0, np.random.default_rng(4),
                               MultisineDesign(realizations=1, periods=3, f0=0.1),
                               SensorOptions(), z_amplitude=0.025)[0]
    assert not np.allclose(rec.z[:5000], rec.z[5000:10000])
    floor = noise_floor([rec], warmup=0.0)
    assert floor['repeated_periods'] == pytest.approx(0.27, rel=0.05)
    assert floor['warning'] is None


def test_portmanteau_and_cross_correlation_tests_separate_white_from_structured():
    rng = np.random.default_rng(3)
    n = 5000
    white = rng.standard_normal(n)
    assert chi2.sf(ljung_box(white, 25), 25) > LEVEL
    coloured = lfilter([1.0], [1.0, -0.2], white)             # AR(1), ρ_1 = 0.2
    assert chi2.sf(ljung_box(coloured, 25), 25) < 1e-6
    u = lfilter([1.0], [1.0, -0.9], rng.standard_normal(n))   # a coloured input
    s, dof, _ = cross_correlation(white, u, 25)
    assert chi2.sf(s, dof) > LEVEL
    leak = white + 0.1 * np.roll(u, 3)                        # e carries u(t − 3)
    s, dof, _ = cross_correlation(leak, u, 25)
    assert chi2.sf(s, dof) < 1e-6


def fit_truth_plant(tmp_path, name, hidden, capsys):
    plant = tp.case_plant(hidden, seed=1)
    path = tp.write(name, plant, tp.BenchRun(seed=1, moving=True, periods=2), str(tmp_path))
    out = tmp_path / name
    assert main(['sysid', 'fit', path, '--out', str(out), '--grid-points', '3',
                 '--no-progress']) == 0
    return plant, json.loads((out / 'sysid_report.json').read_text()), capsys.readouterr().out


def test_null_with_moved_parameters_is_adequate_and_recovered_within_5_percent(tmp_path,
                                                                               capsys):
    plant, report, printed = fit_truth_plant(tmp_path, 'null', {}, capsys)
    form = report['model_form']
    assert form['verdict'] == 'adequate', form['failed']
    assert form['tests']['residual_to_floor']['ratio'] < 1.1
    assert 'model form adequate' in printed
    for name in ('viscous_damping', 'coulomb_friction', 'cable_stiffness'):
        truth = plant.params[name]
        assert truth != tp.TABLE1[name]                       # really moved
        err = report['estimates'][name]['value'] / truth - 1.0
        assert abs(err) < 0.05 or form['trust'][name].startswith('cannot trust'), name
        assert abs(err) < 0.05, (name, err)


def test_cable_damping_makes_the_report_say_the_form_fails(tmp_path, capsys):
    _, report, printed = fit_truth_plant(tmp_path, 'damped',
                                         {'cable_damping': {'coefficient': 3000.0}}, capsys)
    form = report['model_form']
    assert form['verdict'] == 'inadequate'
    assert not form['tests']['whiteness']['passed']
    assert 'MODEL FORM INADEQUATE' in printed and 'conditional' in printed
    assert 'rths diagnose' in printed
    for name in report['estimates']:
        assert form['trust'][name].startswith('cannot trust')


def test_carriage_noise_leaves_the_null_white_to_the_record_ends():
    """2 µm of carriage-sensor noise: the fit low-passes the measured z, and a zero-phase
    filter of the carriage's sines left 20–90 µm transients in the last 0.5 s (newtons of
    force through k_cable): at the plant's true parameters the residual failed whiteness
    (Ljung–Box Q ≈ 6100 on 25 lags) and 31 of 40 such nulls were called inadequate.  The sines
    are now fitted, not filtered: z within a few µm everywhere, the residual white."""
    from rths_nodes.motor_model import MotorCableParams
    from rths_nodes.sysid.adequacy import residuals
    from rths_nodes.sysid.greybox import carriage_input
    plant = tp.Plant(tp.moved_parameters(6), {}, 'set_valued')
    run = tp.BenchRun(seed=6, moving=True, periods=3)
    rec = tp.generate('noisy', plant, run)
    clean = tp.generate('clean', plant, replace(run, carriage_noise=0.0))
    assert np.std(rec.z - clean.z) == pytest.approx(tp.CARRIAGE_NOISE, rel=0.05)
    err = carriage_input(rec.z, rec.dt) - clean.z
    assert np.max(np.abs(err[:500])) < 5e-6 and np.max(np.abs(err[-500:])) < 5e-6
    assert np.sqrt(np.mean(err[500:-500] ** 2)) < 0.25 * tp.CARRIAGE_NOISE
    e = residuals(MotorCableParams(**plant.params), rec, 4, 1.0)
    assert chi2.sf(ljung_box(e, 25), 25) > LEVEL
