"""Faithful simulation of the nominal model (issue 9, point 4).

The mechanical_1dof family discretises its linear part exactly (matrix exponential, input
held zero-order or first-order as the recording implies).  Checked against scipy: the kernel
against `scipy.signal.lsim` with the true parameters, and the linear nominal model the tool
calibrates (`rths diagnose`'s baseline) against an ordinary output-error fit of the same
structure done here with `lsim` + `least_squares`, on a lightly damped oscillator
(ζ = 0.02) whose resonance is at a tenth of the sampling rate (100 Hz at 1 kHz).

Measured held-out RMSE (position, zero-order hold, noise σ = 2e-7 m, 4000 + 2000 samples):
    scipy OE fit (lsim + least_squares):                           1.993e-7 m
    before (semi-implicit Euler, 4 fixed substeps; commit 157a5df): 7.77e-6 m, 39× the OE fit
        (calibrated k 4 % low, c = 59.3 N s/m against 25.1: the integrator's phase and
        damping errors at ω·h = 0.16 were absorbed into the parameters)
    after (exact ZOH, one substep chosen from the poles):          1.993e-7 m, +0.00 %
        (k and c within 0.01 % of the reference fit); first-order hold likewise.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.signal import lsim

from rths_nodes.diagnosis.families import load_model
from rths_nodes.diagnosis.families.mechanical_1dof import (
    _terms, auto_substeps, simulate_1dof, substep_tables)
from rths_nodes.diagnosis.selection import diagnose

DT = 1e-3                      # sample interval [s] (1 kHz)
MASS = 1.0                     # m [kg]
F_N = 100.0                    # resonance [Hz]: a tenth of the sampling rate
ZETA = 0.02                    # damping ratio [-]
STIFFNESS = MASS * (2 * np.pi * F_N) ** 2        # k [N/m]
VISCOUS = 2 * ZETA * MASS * 2 * np.pi * F_N      # c [N s/m]
GAIN = 1.0                     # g [N/V]
NOISE = 2e-7                   # position noise σ [m]


def _system(k_over_m, c_over_m, g_over_m):
    a = np.array([[0.0, 1.0], [-k_over_m, -c_over_m]])
    return a, np.array([[0.0], [g_over_m]]), np.array([[1.0, 0.0]]), np.zeros((1, 1))


def _scipy_response(theta, u, hold):
    """Position [m] from rest for u [V], scipy's own discretisation (interp = FOH)."""
    t = np.arange(u.size) * DT
    return lsim(_system(*theta), u, t, interp=(hold == 'foh'))[1]


def _input(seed, n):
    """Random input [V], white up to 250 Hz: it excites the 100 Hz resonance."""
    rng = np.random.default_rng(seed)
    spec = np.zeros(n // 2 + 1, complex)
    f = np.fft.rfftfreq(n, DT)
    band = (f > 0.5) & (f < 250.0)
    spec[band] = np.exp(2j * np.pi * rng.uniform(size=band.sum()))
    u = np.fft.irfft(spec, n)
    return u / np.std(u)


def _recording(path, seed, hold, n):
    u = _input(seed, n)
    truth = (STIFFNESS / MASS, VISCOUS / MASS, GAIN / MASS)
    noise = NOISE * np.random.default_rng(seed + 100).standard_normal(n)
    q = _scipy_response(truth, u, hold) + noise
    t = np.arange(n) * DT
    np.savetxt(path, np.column_stack([t, u, q]), delimiter=',', header='t,u,q', comments='')
    return u, q


@pytest.mark.parametrize('hold', ['zoh', 'foh'])
def test_kernel_matches_lsim_with_true_parameters(hold):
    u = _input(1, 3000)
    v = _terms({'mass': MASS, 'gain': GAIN, 'stiffness': STIFFNESS, 'viscous': VISCOUS}, {})
    assert auto_substeps(v, DT) == 1           # nothing held explicitly: exact in one step
    for substeps in (1, 3):
        q, _ = simulate_1dof(u, DT, substeps, v, substep_tables(v, DT, substeps),
                             hold == 'foh')
        ref = _scipy_response((STIFFNESS / MASS, VISCOUS / MASS, GAIN / MASS), u, hold)
        assert np.max(np.abs(q - ref)) < 1e-9 * np.max(np.abs(ref))


def test_substeps_follow_the_poles():
    v = _terms({'mass': MASS, 'gain': GAIN, 'stiffness': STIFFNESS, 'viscous': VISCOUS,
                'coulomb': 1.0}, {})
    assert auto_substeps(v, DT) == 4          # set-valued friction: stick instants to dt/4
    stiff = _terms({'mass': MASS, 'gain': GAIN, 'stiffness': STIFFNESS, 'coulomb': 1.0},
                   {'presliding_friction': {'stiffness': 100 * STIFFNESS, 'damping': 0.0}})
    # bristle pole √((k + σ0)/m) ≈ 6.3e3 rad/s: |pole|·h ≤ 0.2 needs 32 substeps at 1 kHz
    assert auto_substeps(stiff, DT) == int(np.ceil(DT * np.sqrt(101 * STIFFNESS) / 0.2))


@pytest.mark.parametrize('hold', ['zoh', 'foh'])
def test_calibrated_linear_model_matches_scipy_output_error_fit(tmp_path, hold):
    est_path, val_path = tmp_path / 'est.csv', tmp_path / 'val.csv'
    u_est, q_est = _recording(est_path, 11, hold, 4000)
    u_val, q_val = _recording(val_path, 12, hold, 2000)
    start = {'mass': MASS, 'gain': 0.9 * GAIN, 'stiffness': 0.93 * STIFFNESS,
             'viscous': 1.3 * VISCOUS}
    model = tmp_path / 'model.yaml'
    model.write_text(
        'mechanical_1dof:\n'
        f'  mass: {MASS}\n  gain: {start["gain"]}\n  stiffness: {start["stiffness"]}\n'
        f'  viscous: {start["viscous"]}\n  coulomb: null\n  offset: null\n'
        f'  output: position\n  evaluation: simulation\n  input_hold: {hold}\n'
        '  calibrate: [gain, stiffness, viscous]\n'
        '  signals: {time: t, input: u, output: q}\n')
    family = load_model(model)
    report = diagnose(family, [family.load(str(est_path))], [family.load(str(val_path))],
                      candidates=['offset'])['report']
    tool = report['baseline']['validation_rmse']['position']

    # the reference: output-error fit of (k/m, c/m, g/m) with scipy's simulation
    x0 = np.array([start['stiffness'], start['viscous'], start['gain']]) / MASS
    sol = least_squares(lambda x: (_scipy_response(x * x0, u_est, hold) - q_est) / NOISE,
                        np.ones(3), x_scale='jac')
    ref = float(np.sqrt(np.mean((_scipy_response(sol.x * x0, u_val, hold) - q_val) ** 2)))
    print(f'\n{hold}: held-out RMSE tool {tool:.4g} m, scipy OE fit {ref:.4g} m '
          f'({100 * (tool / ref - 1):+.2f} %), noise {NOISE:.3g} m')
    assert ref < 1.2 * NOISE                      # the reference fit is at the floor
    assert abs(tool / ref - 1.0) < 0.02
    # only the ratios to the mass are identifiable from u → q
    cal = dict(start, **report['baseline']['calibrated'])
    assert cal['stiffness'] / cal['mass'] == pytest.approx(sol.x[0] * x0[0], rel=1e-4)
    assert cal['viscous'] / cal['mass'] == pytest.approx(sol.x[1] * x0[1], rel=1e-3)
    assert cal['stiffness'] / cal['mass'] == pytest.approx(STIFFNESS / MASS, rel=1e-3)
