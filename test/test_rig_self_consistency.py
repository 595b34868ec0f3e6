"""Self-consistency: on recordings of the rig itself (engine and composed graph), the Eq. 3
model with the parameters the rig ran with reproduces the recorded actuator state to the
load-cell noise, and `rths sysid fit` recovers those parameters within their standard errors.

The rig's controller changes the torque in each of its substeps and the state is recorded at
the end of each control step; the recording carries the substep torques and z's rate, and
the model replays them (BenchRecording.substep_inputs)."""
import json

import numpy as np
import pytest

from conftest import config_with
from graph_tools import isolated_env, launch
from rths_nodes.actuator_mechanisms import mechanism_vector
from rths_nodes.actuator_mechanisms import simulate as simulate_augmented
from rths_nodes.bench_io import BenchRecording, read_bench_recording, write_bench_recording_mcap
from rths_nodes.cli import main
from rths_nodes.config import CONFIG_DIR
from rths_nodes.engine import Engine
from rths_nodes.motor_model import MotorCableParams
from rths_nodes.sysid.greybox import simulate_recording
from rths_nodes.sysid.report import load_actuator_yaml

DURATION = 4.0      # [s] of lab time: 1 s warm-up and 3 s fitted
NOISE = 0.27        # load_cell_noise of config/default.yaml [N]
MODEL = str(CONFIG_DIR / 'actuator.yaml')
FITTED = ('viscous_damping', 'coulomb_friction', 'cable_stiffness', 'motor_stiffness')


@pytest.fixture(scope='module')
def engine_run(tmp_path_factory):
    base = tmp_path_factory.mktemp('rig')
    result = Engine(config_with(clock={'duration': DURATION}, shared={'seed': 5}),
                    base / 'engine.mcap', base / 'md').run()
    assert result.end_reason == 'completed'
    return base / 'engine.mcap'


def test_the_rig_ran_with_the_model_file():
    """The premise: the default configuration's actuator block is config/actuator.yaml."""
    params = config_with().node('actuator')
    model = load_actuator_yaml(MODEL)
    for name in FITTED + ('inertia', 'pulley_radius'):
        assert params[f'motor.{name}'] == getattr(model, name)
    assert params['load_cell_noise'] == NOISE


def test_the_recording_carries_every_substep_torque(engine_run, tmp_path):
    rec = read_bench_recording(engine_run)
    assert rec.tau_sub.shape == (len(rec), 5)
    np.testing.assert_array_equal(rec.tau_sub[:, -1], rec.tau_in)   # tau_in: the last one
    assert np.ptp(rec.tau_sub, axis=1).max() > 0.05   # the torque changes within a step
    assert np.ptp(rec.z) > 1e-3 and np.abs(rec.z_rate).max() > 1e-3   # the fairlead moves
    copy = tmp_path / 'copy.mcap'
    write_bench_recording_mcap(rec, copy)
    back = read_bench_recording(copy)
    np.testing.assert_array_equal(back.tau_sub, rec.tau_sub)
    np.testing.assert_array_equal(back.z_rate, rec.z_rate)


def residuals(rec, theta, f_out):
    keep = slice(int(1.0 / rec.dt), None)
    return f_out[keep] - rec.f_out[keep], theta[keep] - rec.theta[keep]


def test_nominal_model_reproduces_the_recorded_state_to_the_noise(engine_run):
    """θ is the rig's own state (no encoder): reproduced to rounding.  f_out: the residual
    is the load-cell noise, white.  Both with sysid's kernel and with the mechanisms kernel
    of the diagnosis family (Eq. 3 when no mechanism is given) fed the substep inputs."""
    rec = read_bench_recording(engine_run)
    p = MotorCableParams()
    theta, _, f_out = simulate_recording(p, rec, 2)
    ef, et = residuals(rec, theta, f_out)
    assert np.max(np.abs(et)) < 1e-12
    rms = np.sqrt(np.mean(ef ** 2))
    band = 3.0 / np.sqrt(2.0 * ef.size)               # ±3σ of an RMS of white noise
    assert abs(rms / NOISE - 1.0) < band, rms
    lag1 = np.dot(ef[1:] - ef.mean(), ef[:-1] - ef.mean()) / np.dot(ef - ef.mean(),
                                                                    ef - ef.mean())
    assert abs(lag1) < 3.0 / np.sqrt(ef.size)
    tau, z, z_dot, h = rec.substep_inputs()
    s = rec.tau_sub.shape[1]
    th_m, _, _, _ = simulate_augmented(tau, z, z_dot, h, 1, p.as_array(), mechanism_vector({}),
                                       float(theta[0]), 0.0)
    np.testing.assert_allclose(th_m[::s], theta, rtol=0, atol=1e-15)
    # what the per-sample model did before: the last substep's torque held over the step
    per_sample = BenchRecording(rec.path, rec.t, rec.tau_in, rec.f_out, rec.theta, rec.z)
    held, _, f_held = simulate_recording(p, per_sample, 2)
    assert np.sqrt(np.mean(residuals(rec, held, f_held)[0] ** 2)) > 5.0 * NOISE


def fit_and_compare(run, out):
    assert main(['sysid', 'fit', str(run), '--model', MODEL, '--out', str(out),
                 '--no-progress']) == 0
    report = json.loads((out / 'sysid_report.json').read_text())
    truth = load_actuator_yaml(MODEL)
    for name in FITTED:
        est = report['estimates'][name]
        assert abs(est['value'] - getattr(truth, name)) <= est['se_corrected'], name
    return report


def test_sysid_fit_recovers_the_engine_rigs_parameters(engine_run, tmp_path):
    report = fit_and_compare(engine_run, tmp_path / 'fit')
    assert report['fit_metrics'][0]['rmse'] == pytest.approx(NOISE, rel=0.1)
    assert report['model_form']['verdict'] == 'adequate', report['model_form']['failed']


@pytest.fixture(scope='module')
def composed_run(tmp_path_factory):
    """The same run by the node graph composed in one process."""
    base = tmp_path_factory.mktemp('composed')
    env = isolated_env(3)
    run = base / 'composed.mcap'
    proc = launch(run, env, '--composed', '--duration', DURATION, '--seed', 5)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return run


@pytest.mark.graph
def test_sysid_fit_recovers_the_composed_graphs_parameters(composed_run, tmp_path):
    report = fit_and_compare(composed_run, tmp_path / 'fit')
    assert report['fit_metrics'][0]['rmse'] == pytest.approx(NOISE, rel=0.1)
    assert report['model_form']['verdict'] == 'adequate', report['model_form']['failed']


def diagnose_says(run, out):
    from rths_nodes.diagnosis.families import load_model
    family = load_model(MODEL)
    data = family.load(str(run))
    assert 'tau_fine' in data.inputs                   # replayed at the substep rate
    pred = family.predict(data, family.nominal, {})
    f_rms = float(np.sqrt(np.mean((data.measured['f_out'] - pred.outputs['f_out']) ** 2)))
    assert f_rms == pytest.approx(NOISE, rel=0.1)      # the family model is the rig's plant
    assert np.max(np.abs(data.measured['theta'] - pred.outputs['theta'])) < 1e-12
    assert main(['diagnose', str(run), '--model', MODEL, '--out', str(out),
                 '--no-plots']) == 0
    return json.loads((out / 'report.json').read_text())


def test_diagnose_calls_the_engine_rig_adequate(engine_run, tmp_path):
    report = diagnose_says(engine_run, tmp_path / 'diag')
    assert report['verdict'] == 'adequate', report['verdict']
    assert not report['findings']
    assert report['final']['residual_over_floor']['f_out'] < 1.1


@pytest.mark.graph
def test_diagnose_calls_the_composed_graph_rig_adequate(composed_run, tmp_path):
    report = diagnose_says(composed_run, tmp_path / 'diag')
    assert report['verdict'] == 'adequate', report['verdict']
