"""Cummins' equation in the body proxy (issue 11, points 2, 5a, 5b, 5d).

5b: the fitted state space's kernel against the direct cosine transform of B(ω), and the
    state-space body against the direct-convolution body in an irregular sea;
5d: radiation-only free decay: the mechanical energy lost equals ∫ẋ·F_rad dt, and the decay's
    period and damping ratio equal the frequency-domain values at the natural frequency;
5a: regular waves, small amplitude, no drag: steady-state heave, surge and pitch against the
    RAO from the same BEM data, free and moored with a linear spring at the fairlead.
"""
import math

import numpy as np
import pytest

from conftest import config_with
from rths_nodes.body import WecBody, _memory_force_into, _memory_rate_into, radiation_model
from rths_nodes.config import CONFIG_DIR
from rths_nodes.hydro import database, frequency_domain, radiation
from rths_nodes.rigid_body import rotate

QUIET = {'sensor.position_noise': 0.0, 'sensor.angle_noise': 0.0,
         'sensor.velocity_noise': 0.0, 'sensor.angular_velocity_noise': 0.0}
SURGE, HEAVE, PITCH = 0, 2, 4


@pytest.fixture(scope='module')
def db():
    return database.read(CONFIG_DIR / 'cylinder.nc')


@pytest.fixture(scope='module')
def fit(db):
    return radiation.fit_state_space(db.omega, db.radiation_damping, tolerance=0.01)


def about_g(body, w_o):
    """A wrench given about O [N, N m] as the body takes it: about G where G is now."""
    g = rotate(body.x[3], body.x[4], body.x[5], body.centre_of_gravity)
    return np.concatenate([w_o[:3], w_o[3:] - np.cross(g, w_o[:3])])


def body_with(radiation_model, **wec_body):
    cfg = config_with(wec_body={'radiation': radiation_model, 'heave_drag_coefficient': 0.0,
                                **QUIET, **wec_body})
    return WecBody.from_config(cfg), cfg


# -- 5b ---------------------------------------------------------------------------------------
def test_state_space_kernel_matches_the_cosine_transform(db, fit):
    t = np.arange(0.0, 10.0, 0.01)
    direct = radiation.impulse_response(db.omega, db.radiation_damping, t)
    realised = fit.kernel(t)
    for i, j in radiation.significant_pairs(direct):
        ref = direct[:, i, j]
        nrms = np.sqrt(np.mean((realised[:, i, j] - ref) ** 2)) / np.sqrt(np.mean(ref ** 2))
        assert nrms < 0.05, (i, j, nrms)
    assert {(p.i, p.j) for p in fit.pairs} >= {(0, 0), (2, 2), (4, 4), (0, 4), (4, 0)}
    assert np.all(np.linalg.eigvals(fit.a).real < 0)                     # stable
    scale = np.abs(db.radiation_damping).max(axis=0).diagonal()
    assert fit.passivity_margin(np.linspace(0.01, 21.0, 400), scale) > -0.01   # passive


def test_modal_realisation_as_the_time_step_reads_it(fit):
    """The fit is in real modal form (at most two entries per row of A), and the per-state
    evaluation the body's RK4 runs equals the dense A z + B ẋ and C z."""
    assert max(np.count_nonzero(row) for row in fit.a) <= 2
    index, gain = fit.per_state()
    rng = np.random.default_rng(4)
    for _ in range(3):
        z, v = rng.standard_normal(fit.order), rng.standard_normal(6)
        rate, force = np.full(fit.order, np.nan), np.full(6, np.nan)
        _memory_rate_into(rate, z, v, fit.a, index, gain)
        _memory_force_into(force, z, index, gain)
        np.testing.assert_allclose(rate, fit.a @ z + fit.b @ v, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(force, fit.c @ z, rtol=1e-12, atol=1e-9)


def test_fit_refuses_a_tolerance_it_cannot_reach(db):
    with pytest.raises(ValueError, match='no realisation'):
        radiation.fit_state_space(db.omega, db.radiation_damping, tolerance=1e-6, max_order=3)


def _irregular_heave(model, seconds):
    body, cfg = body_with(model, **{'waves.ramp_time': 2.0})
    wrench = body.static_line_wrench()
    n = int(seconds / cfg.schedule().dt_con)
    heave = np.empty(n)
    for k in range(1, n + 1):
        body.advance(about_g(body, wrench), k)
        heave[k - 1] = body.x[HEAVE]
    return heave


def test_state_space_run_matches_the_convolution_run():
    """Default JONSWAP sea (Hs 0.083 m), free body, 30 s: heave RMS difference < 1 % of the
    heave RMS."""
    ss = _irregular_heave('state_space', 30.0)
    conv = _irregular_heave('convolution', 30.0)
    rms = np.sqrt(np.mean(conv ** 2))
    diff = np.sqrt(np.mean((ss - conv) ** 2)) / rms
    assert rms > 0.005
    assert diff < 0.01, diff


# -- 5d ---------------------------------------------------------------------------------------
def _decay(model, seconds, x0):
    body, cfg = body_with(model, **{'waves.spectrum': 'calm'})
    body.x[:] = x0
    wrench = body.static_line_wrench()
    n = int(seconds / cfg.schedule().dt_con)
    xs, vs, fs = np.empty((n + 1, 6)), np.empty((n + 1, 6)), np.empty((n + 1, 6))
    xs[0], vs[0], fs[0] = body.x, body.v, body.radiation_force()
    for k in range(1, n + 1):
        body.advance(wrench, k)              # the net buoyancy held by a vertical force at G
        xs[k], vs[k], fs[k] = body.x, body.v, body.radiation_force()
    return body, np.arange(n + 1) * cfg.schedule().dt_con, xs, vs, fs


@pytest.mark.parametrize('model', ['state_space', 'convolution'])
def test_decay_energy_lost_equals_energy_radiated(model):
    x0 = np.array([0.0, 0.0, 0.02, 0.0, 0.05, 0.0])      # 2 cm heave, 3 deg pitch
    body, t, xs, vs, fs = _decay(model, 12.0, x0)

    t0 = body.net_buoyancy

    def energy(x, v):
        """Kinetic + hydrostatic + the potential of the holding force −T0 ẑ at G (as G
        rotates: the pendulum stiffness T0 |z_G| in roll and pitch)."""
        g = rotate(x[3], x[4], x[5], body.centre_of_gravity)
        return 0.5 * v @ body.total_mass @ v + 0.5 * x @ body.stiffness @ x + t0 * g[2]
    lost = energy(xs[0], vs[0]) - energy(xs[-1], vs[-1])
    power = np.einsum('ij,ij->i', vs, fs)
    radiated = np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t))
    assert lost > 0.3 * energy(xs[0], vs[0])           # it really decays
    assert radiated == pytest.approx(lost, rel=0.01)


def test_heave_decay_period_and_damping_match_the_frequency_domain(db):
    body, t, xs, _, _ = _decay('state_space', 40.0, np.array([0, 0, 0.02, 0, 0, 0.0]))
    heave = xs[:, HEAVE]
    wn, zeta = frequency_domain.natural_frequency(db, HEAVE, body.total_mass[HEAVE, HEAVE]
                                                  - body.database.added_mass_inf[HEAVE, HEAVE],
                                                  body.stiffness[HEAVE, HEAVE])
    up = np.where((heave[:-1] < 0) & (heave[1:] >= 0))[0]
    crossings = t[up] - heave[up] * (t[up + 1] - t[up]) / (heave[up + 1] - heave[up])
    period = np.mean(np.diff(crossings[2:]))
    assert period == pytest.approx(2 * math.pi / (wn * math.sqrt(1 - zeta ** 2)), rel=0.01)
    peaks = [np.max(heave[up[k]:up[k + 1]]) for k in range(2, len(up) - 1)]
    measured_zeta = np.log(peaks[0] / peaks[-1]) / (2 * math.pi * (len(peaks) - 1))
    assert measured_zeta == pytest.approx(zeta, rel=0.05), (measured_zeta, zeta)


# -- 5a ---------------------------------------------------------------------------------------
def mooring_stiffness(body, cfg, omega: float | None = None) -> np.ndarray:
    """The rig's line linearised as a spring at the fairlead about O [N/m, N/rad, N m/rad].

    The rig applies MoorDyn's tension along the cable from the fairlead to the floor pulley:
    axial stiffness EA/L of the tether (config/tether.moordyn.txt, scaled to lab), lateral
    stiffness T0/d (the pretension turning about the pulley a distance d below the keel),
    and the pretension's moment when the keel swings (T0 |z_f| in roll and pitch).  With
    `omega` [rad/s, lab] the axial stiffness is the tether's dynamic one, an elastic rod
    with its mass fixed at the anchor: EA κ / tan(κL), κ = ω_full √(m/EA) (0.5 % below
    EA/L at 2.7 rad/s)."""
    from rths_nodes.moordyn_file import read_moordyn_input
    md = read_moordyn_input(CONFIG_DIR / 'tether.moordyn.txt')
    line = next(iter(md.lines.values()))
    line_type = md.line_types[line['type']]
    ea, mass_per_length = line_type['EA'], line_type['mass']
    froude = cfg.froude()
    t0 = body.net_buoyancy                                       # [N] lab
    k_axial = ea / line['length']                                  # [N/m] full
    if omega is not None:
        kappa = omega / froude.factor('time') * math.sqrt(mass_per_length / ea)
        k_axial = ea * kappa / math.tan(kappa * line['length'])
    k_axial /= froude.factor('stiffness')
    pulley = np.array(cfg.node('actuator')['pulley_position'])
    k_lateral = t0 / np.linalg.norm(body.fairlead - pulley)
    r = body.fairlead
    skew = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    jac = np.hstack([np.eye(3), -skew])                            # point displacement
    k = jac.T @ np.diag([k_lateral, k_lateral, k_axial]) @ jac
    k[3, 3] += t0 * abs(r[2])
    k[4, 4] += t0 * abs(r[2])
    return k


def _steady_response(omega, k_moor, periods_to_fit=8):
    height = 0.01                                                   # 1 cm: small amplitude
    body, cfg = body_with('state_space', **{'waves.spectrum': 'regular',
                                            'waves.significant_height': height,
                                            'waves.peak_period': 2 * math.pi / omega,
                                            'waves.ramp_time': 15.0})
    dt = cfg.schedule().dt_con
    static = body.static_line_wrench()
    n = int((70.0 + periods_to_fit * 2 * math.pi / omega) / dt)
    xs = np.empty((n, 6))
    for k in range(1, n + 1):
        w_o = static - k_moor @ body.x if k_moor is not None else static
        body.advance(about_g(body, w_o), k)
        xs[k - 1] = body.x
    t = np.arange(1, n + 1) * dt
    keep = t > t[-1] - periods_to_fit * 2 * math.pi / omega
    basis = np.column_stack([np.ones(keep.sum()), t[keep], np.cos(omega * t[keep]),
                             np.sin(omega * t[keep])])
    coef = np.linalg.lstsq(basis, xs[keep], rcond=None)[0]
    # x = Re[X e^{-iωt}] a  ->  cos coefficient Re X, sin coefficient Im X
    return (coef[2] + 1j * coef[3]) / (height / 2), body


@pytest.mark.parametrize('moored', [False, True], ids=['free', 'moored'])
def test_regular_wave_response_matches_the_rao(db, moored):
    """Six periods across the flume band (lab 0.9-3.9 s, full scale 3.1-13.6 s)."""
    omegas = [1.6, 2.4, 3.0, 4.4, 5.5, 7.0]
    errors = {}
    for omega in omegas:
        body, cfg = body_with('state_space')
        k_moor = mooring_stiffness(body, cfg) if moored else None
        measured, body = _steady_response(omega, k_moor)
        stiffness = body.stiffness + (k_moor if moored else 0.0)
        expected = frequency_domain.rao(db, omega, body.rigid_mass, stiffness)[0]
        for dof in (SURGE, HEAVE, PITCH):
            errors[omega, dof] = abs(measured[dof] - expected[dof]) / abs(expected[dof])
    worst = max(errors, key=errors.get)
    assert errors[worst] < 0.02, (worst, errors)


@pytest.mark.parametrize('key,value,message', [
    ('radiation', 'memory', "wec_body.radiation = 'memory' must be 'constant', 'state_space'"),
    ('radiation_fit_tolerance', 0.9, 'wec_body.radiation_fit_tolerance = 0.9 must be between'),
    ('radiation_kernel_length', -1.0, 'wec_body.radiation_kernel_length = -1.0 must be > 0'),
    ('hydro_database', 'missing.nc', "wec_body.hydro_database = 'missing.nc': no such file"),
])
def test_bad_radiation_keys_are_named(key, value, message):
    from rths_nodes.config import ConfigError
    with pytest.raises(ConfigError, match=message.replace('.', r'\.').replace('(', r'\(')) as e:
        config_with(wec_body={key: value})
    assert '\n' not in str(e.value)


def test_database_without_infinite_frequency_added_mass_is_refused(tmp_path):
    """WEC-Sim's stored file has no A∞: the memory model says so instead of guessing."""
    from rths_nodes.data_files import data_file
    with pytest.raises(ValueError, match='no infinite-frequency added mass'):
        body_with('state_space', hydro_database=str(data_file('wecsim_cylinder',
                                                                'cylinder_hydrodynamics.nc')))


def test_the_fit_is_cached_by_the_database_content(tmp_path):
    """A study point brings its own copy of the database: the same bytes under another path
    reuse the process's fit instead of fitting again (0.2 s per point)."""
    copy = tmp_path / 'copy.nc'
    copy.write_bytes((CONFIG_DIR / 'cylinder.nc').read_bytes())
    args = ('state_space', 0.002, 10.0, 0.01)
    assert radiation_model(copy, *args)[1] is radiation_model(CONFIG_DIR / 'cylinder.nc',
                                                              *args)[1]
