"""Virtual bench: multisine design, ramp, sensors, determinism."""
import numpy as np
import pytest

from rths_nodes.motor_model import MotorCableParams
from rths_nodes.sysid.bench import (MultisineDesign, SensorOptions, design_multisine,
                                    multisine_recordings, ramp_recording, toe_take_up)


def test_multisine_exact_periods_range_and_band():
    design = MultisineDesign()
    taus = design_multisine(design, 1000.0, np.random.default_rng(3))
    assert len(taus) == 3
    n = int(1000.0 / design.f0)
    for tau in taus:
        assert tau.shape == (3 * n,)
        np.testing.assert_array_equal(tau[:n], tau[n:2 * n])
        np.testing.assert_array_equal(tau[:n], tau[2 * n:])
        assert tau.min() == pytest.approx(24.0, abs=1e-12)
        assert tau.max() == pytest.approx(28.0, abs=1e-12)
        spec = np.abs(np.fft.rfft(tau[:n] - tau[:n].mean()))
        freqs = np.fft.rfftfreq(n, 1e-3)
        inside = (freqs >= 0.2 - 1e-9) & (freqs <= 1.25 + 1e-9)
        assert spec[~inside].max() < 1e-9 * spec[inside].max()
        assert np.all(spec[inside] > 0.1 * spec[inside].max())   # every line excited
    assert not np.allclose(taus[0], taus[1])                      # distinct realizations


def test_multisine_rejects_inexact_period_and_schroeder_realizations():
    with pytest.raises(ValueError, match='whole multiple'):
        design_multisine(MultisineDesign(f0=0.03), 1000.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match='Schroeder'):
        design_multisine(MultisineDesign(phases='schroeder'), 1000.0, np.random.default_rng(0))
    one = design_multisine(MultisineDesign(phases='schroeder', realizations=1), 500.0,
                           np.random.default_rng(0))
    assert len(one) == 1 and one[0].shape == (3 * 10000,)


def test_recordings_are_deterministic_and_noisy_as_configured():
    p = MotorCableParams()
    design = MultisineDesign(realizations=1, periods=1)
    a = multisine_recordings(p, 1000.0, np.random.default_rng(5), design)[0]
    b = multisine_recordings(p, 1000.0, np.random.default_rng(5), design)[0]
    np.testing.assert_array_equal(a.f_out, b.f_out)
    clean = multisine_recordings(p, 1000.0, np.random.default_rng(5), design,
                                 SensorOptions(force_noise=0.0, encoder_counts=0))[0]
    noise = a.f_out - clean.f_out
    assert noise.std() == pytest.approx(0.27, rel=0.03)
    q = 2 * np.pi / 2 ** 20
    np.testing.assert_allclose(a.theta / q, np.round(a.theta / q), atol=1e-6)
    assert np.max(np.abs(a.theta - clean.theta)) <= q / 2 + 1e-12
    # static gain of Eq. 3: f_out ≈ τ_in / r within the friction deadband (±τ_c/r)
    assert np.max(np.abs(clean.f_out - clean.tau_in / p.pulley_radius)) < 1.2 * 0.401 / 0.1143


def test_driven_carriage_column():
    p = MotorCableParams()
    design = MultisineDesign(realizations=1, periods=1, f0=0.1)
    rec = multisine_recordings(p, 500.0, np.random.default_rng(1), design,
                               SensorOptions(force_noise=0.0, encoder_counts=0),
                               z_amplitude=1e-3)[0]
    assert rec.z is not None and np.max(np.abs(rec.z)) == pytest.approx(1e-3, rel=1e-3)
    np.testing.assert_allclose(rec.f_out, p.cable_stiffness * (rec.z + p.pulley_radius * rec.theta),
                               rtol=1e-9)


@pytest.mark.parametrize('mechanisms', [None, {'stribeck_friction': {'tau_s': 1.5, 'v_s': 0.3}}])
def test_driven_carriage_recording_is_what_the_fits_simulate(mechanisms, tmp_path):
    """A bench carriage moves on within each sample, as `sysid fit` and `diagnose` simulate
    it: at the plant's own parameters both reproduce a noiseless driven-carriage recording
    (25 mm at 0.5 Hz, the rig's drum speeds) to far below the load cell's 0.27 N.  Holding z
    over each sample instead lags the line by dt/2: about 20 N RMS here."""
    from conftest import ROOT

    from rths_nodes.bench_io import write_bench_recording_csv
    from rths_nodes.diagnosis.families import load_model
    from rths_nodes.diagnosis.selection import predictions
    from rths_nodes.sysid.greybox import simulate_recording
    p = MotorCableParams()
    design = MultisineDesign(realizations=1, periods=1, f0=0.1)
    rec = multisine_recordings(p, 500.0, np.random.default_rng(1), design,
                               SensorOptions(force_noise=0.0, encoder_counts=0),
                               z_amplitude=0.025, mechanisms=mechanisms)[0]
    if mechanisms is None:
        _, _, f_fit = simulate_recording(p, rec, 10)
        assert np.sqrt(np.mean((f_fit - rec.f_out) ** 2)) < 0.02
    family = load_model(str(ROOT / 'config' / 'actuator.yaml'))
    write_bench_recording_csv(rec, tmp_path / 'driven.csv')
    ds = family.load(str(tmp_path / 'driven.csv'))
    out = predictions(family, [ds], dict(family.nominal), mechanisms or {})[0].outputs
    assert np.sqrt(np.mean((out['f_out'] - rec.f_out) ** 2)) < 0.05


def test_ramp_and_toe_law():
    k_s, x_t = 2.5e4, 4e-3
    f = np.array([0.0, k_s * x_t / 8, k_s * x_t / 2, 200.0])
    x = toe_take_up(f, k_s, x_t) + f / k_s
    np.testing.assert_allclose(x, [0.0, x_t / 2, x_t, 200.0 / k_s + x_t / 2])
    rec = ramp_recording(MotorCableParams(), 1000.0, np.random.default_rng(0),
                         SensorOptions(force_noise=0.0, encoder_counts=0))
    assert rec.t[-1] == pytest.approx(60.0) and rec.tau_in[-1] == pytest.approx(30.0)
    assert rec.f_out[-1] == pytest.approx((30.0 - 0.401) / 0.1143, rel=0.01)
