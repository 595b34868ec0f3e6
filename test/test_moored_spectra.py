"""Issue 11, point 5e: with the line attached (the whole loop: rate transition, MoorDyn,
actuator), the default sea's heave and pitch spectra against RAO × wave spectrum in the
energetic band, within 5 %.

The sea is the run's own components (same seed), so the frequency-domain reference is the
deterministic response Σ a_i Re[RAO(ω_i) e^{−i(ω_i t + φ_i)}] rather than a spectral estimate:
both records are windowed alike (t > 30 s, after the ramp and the transient) and their
variance in the energetic band (FFT bins where the wave spectrum exceeds a quarter of its
peak) compared.  The RAO uses the BEM data of the memory model and the tether linearised as
a spring at the fairlead (test_radiation.mooring_stiffness at each component's frequency:
MoorDyn's tension per fairlead heave is the elastic rod's EA κ/tan κL within 0.5 %);
heave drag is off (linear).  The actuator is config/compensated.yaml's (force tracking
within ~1 % at wave frequencies): with the default controller the winch delivers 94 % of the
commanded tension amplitude, the line is 6 % softer than MoorDyn's and the heave variance
7 % above the RAO's, which is the rig's tracking error, not the body's.
"""
import math

import numpy as np
import pytest

from rths_nodes.config import CONFIG_DIR, load_config
from rths_nodes.engine import Engine
from rths_nodes.hydro import frequency_domain
from test_radiation import mooring_stiffness

HEAVE, PITCH = 2, 4
SETTLE = 30.0          # [s] lab


def _moored_run(tmp_path, model, duration, controller='compensated'):
    files = [CONFIG_DIR / 'default.yaml'] + ([CONFIG_DIR / 'compensated.yaml']
                                             if controller == 'compensated' else [])
    cfg = load_config(files, overrides={
        'clock': {'duration': duration},
        'wec_body': {'radiation': model, 'heave_drag_coefficient': 0.0},
        'actuator': {'load_cell_noise': 0.0}})
    engine = Engine(cfg, None, tmp_path, trace=True)
    result = engine.run()
    assert result.end_reason == 'completed'
    return engine.body, cfg, engine.trace.position


def band_variance(t, x, omega_band):
    spectrum = np.fft.rfft(x - x.mean())
    omega = 2 * math.pi * np.fft.rfftfreq(len(x), t[1] - t[0])
    keep = (omega >= omega_band[0]) & (omega <= omega_band[1])
    return 2 * np.sum(np.abs(spectrum[keep]) ** 2) / len(x) ** 2


@pytest.mark.parametrize('model', ['state_space'])
def test_moored_heave_and_pitch_spectra_match_rao_times_wave_spectrum(tmp_path, model):
    body, cfg, x = _moored_run(tmp_path, model, 150.0)
    dt = cfg.schedule().dt_con
    t = np.arange(len(x)) * dt
    keep = t >= SETTLE
    sea = body.excitation.sea
    rao = np.array([frequency_domain.rao(body.database, w, body.rigid_mass,
                                         body.stiffness + mooring_stiffness(body, cfg, w))[0]
                    for w in sea.omega])
    density = sea.amplitude ** 2
    energetic = sea.omega[density > 0.25 * density.max()]
    band = (energetic.min(), energetic.max())
    arg = np.outer(t[keep], sea.omega) + sea.phase
    for dof in (HEAVE, PITCH):
        expected = (np.cos(arg) * rao[:, dof].real + np.sin(arg) * rao[:, dof].imag) \
            @ sea.amplitude
        measured = band_variance(t[keep], x[keep, dof], band)
        reference = band_variance(t[keep], expected, band)
        assert measured == pytest.approx(reference, rel=0.05), (dof, measured, reference)
