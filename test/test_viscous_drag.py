"""Viscous effects per DOF (issue 11, point 4): WEC-Sim's linearDamping and viscDrag.

Against closed forms of a single-DOF oscillator with constant coefficients (the memory's own
damping is checked in test_radiation.py): linear damping adds b/(2ω(m + A)) to the
damping ratio; quadratic drag c|ẋ|ẋ makes 1/amplitude grow by 8c/(3(m + A)) per cycle
(energy lost per cycle (8/3) c A³ ω²); the flow velocity the relative drag uses is linear wave
theory's (w = e^{kz} ∂η/∂t, u = e^{kz} × the elevation's quadrature).
"""
import math

import numpy as np
import pytest

from conftest import config_with
from rths_nodes.body import WecBody, _flow_block
from rths_nodes.config import ConfigError

QUIET = {'sensor.position_noise': 0.0, 'sensor.angle_noise': 0.0,
         'sensor.velocity_noise': 0.0, 'sensor.angular_velocity_noise': 0.0}
HEAVE = 2
ZERO6 = [0.0] * 6


def _decay(seconds, **wec_body):
    cfg = config_with(wec_body={'waves.spectrum': 'calm', 'heave_drag_coefficient': 0.0,
                                'radiation': 'constant', 'radiation_damping': [0.0] * 36,
                                **QUIET, **wec_body})
    body = WecBody.from_config(cfg)
    body.x[HEAVE] = 0.05
    wrench = body.static_line_wrench()
    n = int(seconds / cfg.schedule().dt_con)
    heave = np.empty(n)
    for k in range(1, n + 1):
        body.advance(wrench, k)
        heave[k - 1] = body.x[HEAVE]
    return body, heave


def _peaks(x):
    inner = (x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]) & (x[1:-1] > 0)
    return x[1:-1][inner]


def test_linear_damping_adds_its_damping_ratio():
    b_lin = 150.0                                          # [N s/m]
    damping = [0.0] * 36
    damping[2 * 6 + 2] = b_lin
    body, heave = _decay(20.0, **{'viscous.linear_damping': damping})
    m, c = body.total_mass[HEAVE, HEAVE], body.stiffness[HEAVE, HEAVE]
    zeta = b_lin / (2 * math.sqrt(c * m))
    peaks = _peaks(heave)
    measured = np.log(peaks[0] / peaks[5]) / (2 * math.pi * 5)
    assert measured == pytest.approx(zeta / math.sqrt(1 - zeta ** 2), rel=0.01)


def test_quadratic_drag_amplitude_decay():
    cd, area = 1.0, 0.4                                    # [-], [m^2]
    body, heave = _decay(20.0, **{'viscous.drag_coefficient': [0, 0, cd, 0, 0, 0],
                                  'viscous.characteristic_area': [0, 0, area, 0, 0, 0]})
    m = body.total_mass[HEAVE, HEAVE]
    c = 0.5 * 1000.0 * cd * area
    inverse = 1.0 / _peaks(heave)[:8]
    slope = np.polyfit(np.arange(len(inverse)), inverse, 1)[0]
    assert slope == pytest.approx(8 * c / (3 * m), rel=0.03)
    # the heave drag of the flat bottom is the same law: C_d 0.5 on πR² adds to it
    body2, heave2 = _decay(20.0, heave_drag_coefficient=0.5)
    c2 = 0.5 * 1000.0 * 0.5 * math.pi * 0.35 ** 2
    slope2 = np.polyfit(np.arange(8), 1.0 / _peaks(heave2)[:8], 1)[0]
    assert slope2 == pytest.approx(8 * c2 / (3 * m), rel=0.03)


def test_flow_velocity_is_linear_wave_theory():
    omega = np.array([2.0, 4.5])
    amplitude = np.array([0.02, 0.01])
    phase = np.array([0.3, 1.9])
    depth = -0.3
    decay = np.exp(omega ** 2 / 9.81 * depth)
    dt = 1e-4
    flow = _flow_block(3.0, dt, 3, omega, phase, amplitude, decay, 0.0)

    def eta(t, weights):
        return np.sum(weights * amplitude * np.cos(omega * t + phase))
    deta = (eta(3.0 + 2 * dt, decay) - eta(3.0, decay)) / (2 * dt)        # w = e^{kz} dη/dt
    assert flow[1, 2] == pytest.approx(deta, rel=1e-6)
    u = np.sum(amplitude * omega * decay * np.cos(omega * (3.0 + dt) + phase))
    assert flow[1, 0] == pytest.approx(u, rel=1e-12)
    assert np.all(flow[:, [1, 3, 4, 5]] == 0.0)


def test_relative_velocity_drag_against_an_independent_integration(tmp_path):
    """Heave driven by the flow alone: zero wave excitation, drag on the velocity relative to
    the orbital flow at the centre of buoyancy.  The body's RK4 against scipy's solve_ivp of
    (m + A33) z̈ + B33 ż + C33 z + c |ż − w|(ż − w) = 0 (constant coefficients: heave is
    uncoupled), w the same waves' e^{kz} ∂η/∂t with the same ramp.  With drag on the body's
    own velocity the body stays exactly at rest."""
    from scipy.integrate import solve_ivp
    table = tmp_path / 'no_excitation.csv'
    names = ('surge', 'sway', 'heave', 'roll', 'pitch', 'yaw')
    header = ','.join(['omega'] + [f'{d}_re' for d in names] + [f'{d}_im' for d in names])
    np.savetxt(table, np.column_stack([[0.5, 20.0]] + [np.zeros(2)] * 12), delimiter=',',
               header=header, comments='')
    runs = {}
    for relative in (False, True):
        cfg = config_with(wec_body={'waves.spectrum': 'regular', 'waves.significant_height': 0.1,
                                    'waves.peak_period': 2.0, 'waves.ramp_time': 2.0,
                                    'excitation_file': str(table), 'heave_drag_coefficient': 0.0,
                                    'viscous.drag_coefficient': [0, 0, 1.0, 0, 0, 0],
                                    'viscous.characteristic_area': [0, 0, 0.4, 0, 0, 0],
                                    'viscous.relative_velocity': relative,
                                    'radiation': 'constant', **QUIET})
        body = WecBody.from_config(cfg)
        wrench = body.static_line_wrench()
        heave = []
        for k in range(1, 5001):
            body.advance(wrench, k)
            heave.append(body.x[HEAVE])
        runs[relative] = np.array(heave)
    assert np.all(runs[False] == 0.0)
    p = cfg.node('wec_body')
    m = body.total_mass[HEAVE, HEAVE]
    b, c33 = body.damping[HEAVE, HEAVE], body.stiffness[HEAVE, HEAVE]
    c = 0.5 * 1000.0 * 1.0 * 0.4
    omega, a = math.pi, 0.05
    decay = math.exp(omega ** 2 / 9.81 * p['viscous.flow_depth'])

    def rhs(t, y):
        ramp = 0.5 * (1 - math.cos(math.pi * t / 2.0)) if t < 2.0 else 1.0
        u = y[1] + ramp * a * omega * decay * math.sin(omega * t)     # ż − w
        return [y[1], -(b * y[1] + c33 * y[0] + c * abs(u) * u) / m]
    t = np.arange(1, 5001) * 0.002
    ref = solve_ivp(rhs, (0, t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12,
                    max_step=0.001).y[0]
    assert np.ptp(ref) > 1e-3                              # the flow does move it
    assert np.abs(runs[True] - ref).max() < 1e-3 * np.ptp(ref)


@pytest.mark.parametrize('key,value', [
    ('viscous.drag_coefficient', [1.0, 2.0]),
    ('viscous.drag_coefficient', [-1.0, 0, 0, 0, 0, 0]),
    ('viscous.characteristic_area', [0, 0, -0.1, 0, 0, 0]),
    ('viscous.linear_damping', [1.0] * 35),
    ('viscous.relative_velocity', 'yes'),
    ('viscous.flow_depth', 0.5),
])
def test_bad_viscous_keys_are_named(key, value):
    with pytest.raises(ConfigError, match=f'wec_body.{key}'.replace('.', r'\.')):
        config_with(wec_body={key: value})


def test_defaults_add_no_viscous_terms_but_the_heave_drag(default_config):
    body = WecBody.from_config(default_config)
    assert np.all(body.linear_damping == 0.0)
    assert np.array_equal(body.quadratic, [0, 0, body.drag, 0, 0, 0])


@pytest.mark.parametrize('body_overrides', [
    {'radiation': 'state_space', 'viscous.relative_velocity': True},
    {'radiation': 'convolution', 'viscous.drag_coefficient': [1.0, 0, 0, 0, 0, 0],
     'viscous.characteristic_area': [0.44, 0, 0, 0, 0, 0]},
], ids=['state_space_relative_drag', 'convolution_surge_drag'])
def test_warm_up_compiles_the_memory_kernels(body_overrides):
    """kernels.warm_up on a configuration with the memory model and per-DOF drag compiles
    every kernel its run needs (as test_kernels_warm_up checks for the default)."""
    import subprocess
    import sys

    from test_kernels_warm_up import CHECK
    check = CHECK.replace("overrides={'clock': {'duration': 0.1}}",
                          f"overrides={{'clock': {{'duration': 0.1}}, "
                          f"'wec_body': {body_overrides!r}}}")
    assert check != CHECK
    out = subprocess.run([sys.executable, '-c', check], capture_output=True, text=True,
                         check=True, timeout=600)
    assert out.stdout.strip() == '{}', f'compiled during the run: {out.stdout}'
