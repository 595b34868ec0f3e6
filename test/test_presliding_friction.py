"""Presliding friction in the mechanism library (issue 9, point 5).

Recordings of a spring-restrained mass driven by a force are made here by two small
simulators that share nothing with the family kernel (scipy's solve_ivp): one with LuGre
friction (bristle state z, F = σ0·z + σ1·ż, ż = v − σ0·|v|/F_c·z), one with the set-valued
Coulomb law (event-driven: slide until v = 0, stick while |u − k·q| ≤ F_c).  The nominal
model given to `rths diagnose` has the paper's set-valued law.  The LuGre recording must be
diagnosed as presliding friction (or a finding confusable with it, named); the set-valued
recording must not be called presliding.

Measured (commit 1b41acb): LuGre plant → missing_physics, presliding_friction, held-out RMSE
2.8e-4 → 1.03e-6 m against a 1e-6 m noise σ; set-valued plant → adequate, 1.01e-6 m.  The
actuator kernel's presliding law is 6.4e-10 rad from an LSODA solution where the set-valued
law differs by 2.6e-5 rad.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rths_nodes.diagnosis.families import load_model
from rths_nodes.diagnosis.mechanisms import LIBRARY, separating_experiment
from rths_nodes.diagnosis.selection import diagnose

DT = 1e-3            # [s]
PERIOD = 4.0         # multisine period [s]
PERIODS = 3
MASS, K, C, F_C = 1.0, 100.0, 5.0, 1.0       # [kg], [N/m], [N s/m], [N]
SIGMA0, SIGMA1 = 1.0e4, 100.0                # bristle stiffness [N/m], damping [N s/m]
NOISE = 1e-6         # position noise σ [m]


def _force(seed):
    """Periodic force [N]: 0.25–2 Hz lines, 2.5 N peak, so that the motion reverses often
    and part of each period stays below breakaway."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(PERIODS * PERIOD / DT)) * DT
    f = np.arange(1, 9) / PERIOD
    u = sum(np.cos(2 * np.pi * fk * t + rng.uniform(0, 2 * np.pi)) for fk in f)
    return t, 2.5 * u / np.max(np.abs(u))


def _lugre(t, u):
    def rhs(s, x):
        q, v, z = x
        zd = v - SIGMA0 * abs(v) / F_C * z
        f = SIGMA0 * z + SIGMA1 * zd
        return [v, (np.interp(s, t, u) - K * q - C * v - f) / MASS, zd]
    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0, 0.0], method='LSODA', t_eval=t,
                    rtol=1e-8, atol=1e-11, max_step=2e-3)
    return sol.y[0]


def _set_valued(t, u):
    """Event-driven set-valued Coulomb friction, from rest: stick until |u − k·q| reaches
    F_c, slide until the speed crosses zero, then stick again if the forces allow."""
    q_out = np.empty_like(t)
    s, q, v = 0.0, 0.0, 0.0

    def force(s_):
        return np.interp(s_, t, u)

    stick = abs(force(0.0)) <= F_C
    while s < t[-1]:
        if stick:
            def breakaway(s_, x):
                return abs(force(s_) - K * q) - F_C
            breakaway.terminal, breakaway.direction = True, 1
            sol = solve_ivp(lambda s_, x: [0.0], (s, t[-1]), [q], events=breakaway,
                            max_step=DT)
            q_out[(t >= s) & (t <= sol.t[-1])] = q
            s, stick = float(sol.t[-1]), False
            continue
        sign = np.sign(v) if v != 0.0 else np.sign(force(s) - K * q)

        def rhs(s_, x, sign=sign):
            return [x[1], (force(s_) - K * x[0] - C * x[1] - F_C * sign) / MASS]

        def stops(s_, x):
            return x[1]
        stops.terminal, stops.direction = True, -sign
        sol = solve_ivp(rhs, (s, t[-1]), [q, v], events=stops, rtol=1e-10, atol=1e-13,
                        max_step=DT, dense_output=True)
        inside = (t >= s) & (t <= sol.t[-1])
        q_out[inside] = sol.sol(t[inside])[0]
        s, q, v = float(sol.t[-1]), float(sol.y[0, -1]), float(sol.y[1, -1])
        if sol.status == 1:                       # the speed reached zero
            v = 0.0
            stick = abs(force(s) - K * q) <= F_C
    return q_out


def _write(tmp_path, name, law, seed):
    t, u = _force(seed)
    q = law(t, u) + NOISE * np.random.default_rng(seed + 50).standard_normal(t.size)
    path = tmp_path / f'{name}.csv'
    np.savetxt(path, np.column_stack([t, u, q]), delimiter=',', header='t,u,q', comments='')
    return str(path)


def _diagnose(tmp_path, law):
    model = tmp_path / 'model.yaml'
    model.write_text(
        'mechanical_1dof:\n'
        f'  mass: {MASS}\n  gain: 1.0\n  stiffness: {K}\n  viscous: {C}\n'
        f'  coulomb: {F_C}\n  offset: null\n  output: position\n  evaluation: simulation\n'
        '  input_hold: foh         # the force is a sampled continuous signal\n'
        '  calibrate: [viscous, coulomb]\n'
        '  signals: {time: t, input: u, output: q}\n')
    family = load_model(model)
    est = family.load(_write(tmp_path, f'{law.__name__}_est', law, 3))
    val = family.load(_write(tmp_path, f'{law.__name__}_val', law, 4))
    return diagnose(family, [est], [val])['report']


def _named(report):
    return [f['mechanism'] for f in report['findings']], [
        c['mechanism'] for f in report['findings'] for c in f['confusable_with']]


def test_lugre_recording_is_diagnosed_as_presliding(tmp_path):
    r = _diagnose(tmp_path, _lugre)
    found, confusable = _named(r)
    print(f'\nLuGre plant: {r["verdict"]}, found {found}, confusable {confusable}, '
          f'held-out RMSE {r["baseline"]["validation_rmse"]["position"]:.3g} → '
          f'{r["final"]["validation_rmse"]["position"]:.3g} m (noise {NOISE:g} m)')
    assert r['verdict'] == 'missing_physics'
    assert 'presliding_friction' in found + confusable
    if 'presliding_friction' in found:
        got = r['final_model']['mechanisms']['presliding_friction']['stiffness']
        assert SIGMA0 / 3 < got < 3 * SIGMA0
    assert r['final']['validation_rmse']['position'] < \
        0.5 * r['baseline']['validation_rmse']['position']


def test_set_valued_recording_is_not_called_presliding(tmp_path):
    r = _diagnose(tmp_path, _set_valued)
    found, confusable = _named(r)
    print(f'\nset-valued plant: {r["verdict"]}, found {found}, confusable {confusable}, '
          f'held-out RMSE {r["final"]["validation_rmse"]["position"]:.3g} m')
    assert 'presliding_friction' not in found
    assert r['final']['validation_rmse']['position'] < 2.0 * NOISE


@pytest.mark.parametrize('other', ['coulomb_friction', 'regularised_friction',
                                   'viscous_friction'])
def test_presliding_has_its_confusable_pairs_and_separating_experiments(other):
    assert other in LIBRARY['presliding_friction'].confusable_with
    for a, b in (('presliding_friction', other), (other, 'presliding_friction')):
        text = separating_experiment(a, b)       # a named experiment, not the fallback
        assert text in LIBRARY[a].separating_experiment.values() or \
            text in LIBRARY[b].separating_experiment.values()
        assert 'below' in text or 'two speeds' in text or 'held' in text


def _drum_lugre(t, tau, theta0, sigma0, sigma1):
    """Eq. 3's drum (fixed carriage) with LuGre friction, τ_in held over each sample, by
    LSODA: an independent check of the actuator kernel's presliding law."""
    from rths_nodes.motor_model import MotorCableParams
    p = MotorCableParams()
    r = p.pulley_radius
    stiffness = r * r * p.cable_stiffness + r * p.motor_stiffness
    dt = t[1] - t[0]

    def rhs(s, x):
        th, w, zb = x
        zd = w - sigma0 * abs(w) / p.coulomb_friction * zb
        torque = tau[min(int(s / dt + 1e-9), t.size - 1)]
        return [w, (torque - stiffness * th - p.viscous_damping * w - sigma0 * zb -
                    sigma1 * zd) / p.inertia, zd]
    return solve_ivp(rhs, (0.0, t[-1]), [theta0, 0.0, 0.0], t_eval=t, method='LSODA',
                     rtol=1e-9, atol=1e-13, max_step=dt / 4).y[0]


def test_actuator_presliding_kernel_matches_an_independent_lugre_solution():
    from rths_nodes.actuator_mechanisms import mechanism_vector, simulate
    from rths_nodes.motor_model import MotorCableParams
    p = MotorCableParams()
    t = np.arange(3000) * DT
    tau = 26 + 2 * np.sin(2 * np.pi * 0.7 * t) + 0.5 * np.sin(2 * np.pi * 3.1 * t)
    z = np.zeros_like(t)
    theta0 = tau[0] / p.rotational_stiffness
    ref = _drum_lugre(t, tau, theta0, 4000.0, 2.0)
    m = mechanism_vector({'presliding_friction': {'stiffness': 4000.0, 'damping': 2.0}})
    got = simulate(tau, z, z, DT, 4, p.as_array(), m, theta0, 0.0)[0]
    set_valued = simulate(tau, z, z, DT, 4, p.as_array(), mechanism_vector({}), theta0, 0.0)[0]
    effect = np.sqrt(np.mean((set_valued - ref) ** 2))
    error = np.sqrt(np.mean((got - ref) ** 2))
    print(f'\nactuator presliding: kernel error {error:.2g} rad, law effect {effect:.2g} rad')
    assert effect > 1e-5                   # the law matters on the fixed carriage
    assert error < 1e-3 * effect
    assert m[17] == 0.0                    # simulate works on a copy of the bristle state


def test_actuator_node_carries_the_bristle_between_control_steps(tmp_path):
    from rths_nodes.actuator import Actuator
    from rths_nodes.config import CONFIG_DIR, load_config
    model = tmp_path / 'presliding.yaml'
    model.write_text('actuator:\n  ros__parameters:\n    mechanisms:\n'
                     '      presliding_friction: {stiffness: 4000.0, damping: 2.0}\n')
    readings = {}
    for name, files in (('set-valued', [CONFIG_DIR / 'default.yaml']),
                        ('presliding', [CONFIG_DIR / 'default.yaml', model])):
        config = load_config(files, overrides={'actuator': {'load_cell_noise': 0.0}})
        act = Actuator.from_config(config)
        out = [act.step(k, 230.0 + 5.0 * np.sin(0.02 * k), [0, 0, 0], [0, 0, 0], [0, 0, 0],
                        [0, 0, 0]).theta for k in range(800)]
        readings[name] = np.array(out)
        if name == 'presliding':
            assert act._m[17] != 0.0       # the bristle is deflected, and kept in m
    assert np.all(np.isfinite(readings['presliding']))
    # below breakaway the set-valued drum sticks between reversals, the bristle yields
    assert np.ptp(readings['presliding'] - readings['set-valued']) > 1e-7
