"""Honest verdicts and parameters before physics (issue 9, points 1 and 2)."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from rths_nodes.cli import main as rths_main
from rths_nodes.diagnosis.concealed import Case, write_case
from rths_nodes.diagnosis.families import load_model
from rths_nodes.diagnosis.report import final_line, write_report
from rths_nodes.diagnosis.selection import diagnose

ROOT = os.path.join(os.path.dirname(__file__), '..')
ACTUATOR = os.path.join(ROOT, 'config', 'actuator.yaml')


def test_null_with_moved_parameters_is_adequate_with_parameter_changes(tmp_path, capsys):
    """Eq. 3 bench recording with b 20.033 → 23.033 N m s/rad (+15 %) and τ_c 0.401 → 0.341 N m
    (−15 %), nothing else; config/actuator.yaml lists no `calibrate`.  The tool must find the
    identifiable parameters itself, report both moves as parameter_change (not as a
    mechanism) and end `adequate`, every report ending with residual ÷ floor."""
    moved = {'viscous_friction': {'delta_b': 3.0}, 'coulomb_friction': {'delta_tau_c': -0.06}}
    path = write_case(Case('moved-null', moved, False, 21), str(tmp_path))
    out = tmp_path / 'out'
    assert rths_main(['diagnose', path, '--model', ACTUATOR, '--out', str(out),
                      '--no-plots']) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    r = json.loads((out / 'report.json').read_text())
    assert r['verdict'] == 'adequate', (r['floor_test'], r['findings'])
    assert r['findings'] == []
    changes = {c['parameter']: c for c in r['parameter_changes']}
    assert set(changes) >= {'viscous_damping', 'coulomb_friction'}
    assert abs(changes['viscous_damping']['estimate'] - 23.033) < 0.03 * 23.033
    assert abs(changes['coulomb_friction']['estimate'] - 0.341) < 0.05 * 0.341
    assert all(c['kind'] == 'parameter_change' for c in r['parameter_changes'])
    # not identifiable from a fixed carriage at 0.2–1.2 Hz: the motor stiffness (k_motor ≪ r²k)
    assert not r['baseline']['identifiability']['motor_stiffness']['identifiable']
    assert set(r['represented_by_nominal']) == {'viscous_friction', 'coulomb_friction'}
    for o in ('f_out', 'theta'):
        assert 0.9 < r['final']['residual_over_floor'][o] < 1.1
    assert printed[0] == 'verdict: adequate'
    assert any('parameter_change: viscous_damping 20.03 →' in line for line in printed)
    assert printed[-1].startswith('Final held-out residual ÷ noise floor: f_out')
    md = (out / 'report.md').read_text().strip().splitlines()
    assert md[-1].startswith('Final held-out residual ÷ noise floor: f_out')
    assert any('**parameter_change**: coulomb_friction 0.401 →' in line for line in md)
    # at the floor, the standard errors are the parameters' own: no caveat
    assert r['standard_errors']['conditional_on_model_form'] is False
    assert not any('standard errors conditional' in line for line in md + printed)


def test_final_line_gives_the_verdicts_ratio_where_it_differs():
    """A moving carriage's θ (an independent null, as measured before the comparison floor
    added the encoder's error to the noise the carriage carries in): 2.59× the encoder's
    floor, 1.15× the comparison floor the verdict tests; f_out 1.02 and 1.00 (within 10 %:
    one figure)."""
    r = {'final': {'residual_over_floor': {'f_out': 1.02, 'theta': 2.59}},
         'floor_test': {'outputs': {'f_out': {'level': {'residual_over_floor': 1.0}},
                                    'theta': {'level': {'residual_over_floor': 1.15}}}}}
    assert final_line(r) == ('Final held-out residual ÷ noise floor: f_out 1.02, theta 2.59 '
                             '(1.15 over the comparison floor the verdict tests)')
    del r['floor_test']
    assert final_line(r) == 'Final held-out residual ÷ noise floor: f_out 1.02, theta 2.59'


def _play_spring_plant(u: np.ndarray, dt: float, m: float, k: float, c: float, k_h: float,
                       h: float, substeps: int = 20) -> np.ndarray:
    """m q̈ = u − k q − c q̇ − k_h·p, p the play (backlash) operator of q with half-width h
    [m]: a spring attached through play, which no library mechanism represents.  Semi-implicit
    Euler with `substeps` per sample, from rest.  Returns q [m] at the samples."""
    q, v, p = 0.0, 0.0, 0.0
    out = np.empty(u.size)
    step = dt / substeps
    for i, ui in enumerate(u):
        out[i] = q
        for _ in range(substeps):
            v += step * (ui - k * q - c * v - k_h * p) / m
            q += step * v
            p = min(max(p, q - h), q + h)
    return out


def test_effect_outside_the_library_is_unexplained_with_the_black_box_share(tmp_path):
    """A 1-DOF recording from this test's own simulator with a spring behind a ±1 mm play, the
    nominal model linear (mass, stiffness k + k_h, viscous): the verdict must be `unexplained`,
    with the share of the held-out residual a black-box term explains, the closest library
    mechanism and an experiment to tell them apart."""
    dt = 1e-3
    rng = np.random.default_rng(4)
    from scipy.signal import butter, sosfilt
    u = 40.0 * sosfilt(butter(2, 3.0, fs=1 / dt, output='sos'), rng.standard_normal(9000))
    q = _play_spring_plant(u, dt, m=1.0, k=400.0, c=6.0, k_h=400.0, h=1e-3)
    noise = 2e-5
    y = q + noise * rng.standard_normal(q.size)
    t = np.arange(q.size) * dt
    rec = tmp_path / 'play.csv'
    np.savetxt(rec, np.column_stack([t, u, y]), delimiter=',', header='t,u,q', comments='')
    model = tmp_path / 'linear.yaml'
    model.write_text('mechanical_1dof:\n  mass: 1.0\n  gain: 1.0\n  stiffness: 800.0\n'
                     '  viscous: 6.0\n  output: position\n  evaluation: simulation\n'
                     '  substeps: 8\n  signals: {time: t, input: u, output: q}\n')
    family = load_model(model)
    result = diagnose(family, [family.load(str(rec))])
    r = result['report']
    assert r['verdict'] == 'unexplained', (r['findings'], r['floor_test'])
    # above the floor, the re-estimated parameters' standard errors are said to be conditional
    # on a form the data reject
    assert r['standard_errors']['conditional_on_model_form'] is True
    assert r['parameter_changes'] or r['re_estimated_unchanged']
    md = open(write_report(result, str(tmp_path / 'out'), plots=False)['markdown']).read()
    assert '**standard errors conditional**: the final model is not at the noise floor' in md
    assert r['final']['residual_over_floor']['position'] > 1.5
    box = r['unexplained']['black_box']['outputs']['position']
    assert 0.0 < box['held_out_share'] <= 1.0
    assert box['residual_over_floor_after'] < box['residual_over_floor_before']
    assert r['unexplained']['separating_experiment']
    closest = r['unexplained']['closest_mechanism']
    assert closest is None or closest['mechanism'] in r['rejected'][0]['mechanism']
    # the floor is the sensor's, not inflated by the dynamics
    assert abs(r['noise_floor_primary'] / noise - 1.0) < 0.2


class _GivenPrediction:
    """A model family whose prediction of every output is a given series."""

    def __init__(self, outputs: dict):
        self.outputs = outputs

    def predict(self, ds, nominal, mechanisms):
        from rths_nodes.diagnosis.families import Prediction
        return Prediction({k: v[:len(ds)] for k, v in self.outputs.items()}, {})


def _quantised_periodic_output(moving: bool):
    """Three 1000-sample periods: a periodic torque, θ [rad] periodic and read by an encoder
    of step q (its quantisation error repeats every period: a zero period spread), and a
    prediction that carries white noise of 2·q/√12 in, as a noisy measured carriage does."""
    from rths_nodes.diagnosis.families import Dataset
    n_per, periods, q = 1000, 3, 6e-6
    t = np.arange(n_per * periods) * 1e-3
    phase = 2 * np.pi * t / (n_per * 1e-3)
    tau = np.sin(phase) + 0.3 * np.sin(3 * phase + 1.0)
    theta = 2e-3 * np.sin(phase + 0.4)
    carried = 2 * q / np.sqrt(12) * np.random.default_rng(5).standard_normal(t.size)
    inputs = {'tau_in': tau, 'z': 0.02 * np.sin(phase) if moving else np.zeros_like(t)}
    ds = Dataset('bench', t, 1e-3, {'theta': q * np.round(theta / q)}, inputs,
                 {'moving_carriage': moving})
    return ds, _GivenPrediction({'theta': theta + carried}), q / np.sqrt(12), 2 * q / np.sqrt(12)


def test_comparison_floor_adds_the_noise_a_measured_input_carries_to_the_outputs_own():
    """With a moving carriage the noise its sensor carries into the prediction (here white,
    2·q/√12) adds to the encoder's floor q/√12: the comparison floor is √(q²/12 + s_r² − s_y²)
    (period spreads of the residual and of θ; θ's is zero), so a model as good as its inputs
    is at 1.0×.  Without a measured input the spread of the residual is used where larger
    (the rule before: it left such a model 1.12× over)."""
    from rths_nodes.diagnosis.selection import comparison_floors, split_data
    for moving in (True, False):
        ds, family, quantisation, carried = _quantised_periodic_output(moving)
        split = split_data(family, [ds], None)
        (key, floor), = comparison_floors(family, split, {}, {}).items()
        assert split.sigma[key] == pytest.approx(quantisation)
        whole = split.whole[key[0]]
        residual = whole.measured['theta'] - family.outputs['theta']
        if moving:
            assert floor.sigma == pytest.approx(np.hypot(quantisation, carried), rel=0.05)
            assert floor.estimates['output spread'] == 0.0
            assert np.sqrt(np.mean(residual ** 2)) / floor.sigma == pytest.approx(1.0, abs=0.05)
        else:
            assert floor.sigma == pytest.approx(carried, rel=0.05)
            assert np.sqrt(np.mean(residual ** 2)) / floor.sigma > 1.08
