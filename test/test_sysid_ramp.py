"""Static stiffness from the ramp: toe detection and the linear fit (paper's Fig. 4)."""
import numpy as np
import pytest

from rths_nodes.bench_io import RecordingError
from rths_nodes.motor_model import MotorCableParams
from rths_nodes.sysid.bench import SensorOptions, ramp_recording
from rths_nodes.sysid.ramp import fit_ramp

R = 0.1143


@pytest.fixture(scope='module')
def ramp():
    return ramp_recording(MotorCableParams(), 1000.0, np.random.default_rng(11))


def test_ramp_recovers_static_stiffness_and_toe(ramp):
    fit = fit_ramp(ramp, R)
    assert fit.toe_found
    assert fit.k == pytest.approx(2.501e4, rel=0.01)
    assert fit.x0 == pytest.approx(2e-3, rel=0.02)              # x_t / 2 of the toe law
    assert fit.rmse == pytest.approx(0.27, rel=0.1)
    assert 0.85 * 4e-3 < fit.toe_end_x < 1.15 * 4e-3           # toe ends at x_t
    assert abs(fit.k - 2.501e4) < 5 * fit.se_k + 0.002 * 2.501e4
    assert fit.se_k > 0 and fit.n_fit < fit.n_total


@pytest.mark.parametrize('toe_length', [2e-3, 8e-3])
def test_toe_end_follows_the_toe(toe_length):
    rec = ramp_recording(MotorCableParams(), 500.0, np.random.default_rng(2), toe_length=toe_length)
    fit = fit_ramp(rec, R)
    assert 0.8 * toe_length < fit.toe_end_x < 1.2 * toe_length
    assert fit.x0 == pytest.approx(toe_length / 2, rel=0.05)


def test_ramp_needs_encoder():
    rec = ramp_recording(MotorCableParams(), 200.0, np.random.default_rng(0),
                         SensorOptions(record_theta=False))
    with pytest.raises(RecordingError, match="column 'theta'"):
        fit_ramp(rec, R)
