"""Grey-box fit on the virtual bench: truth = Table 1, load-cell noise 0.27 N, prior far off.

Issue #3, item 5: b, τ_c and k_cable within 5 %, validation RMSE ≤ 1.55 N and normalized L2 ≤
0.73 % on a held-out realization; k_motor flagged as not identifiable.
"""
from dataclasses import replace

import numpy as np
import pytest

from rths_nodes.motor_model import MotorCableParams
from rths_nodes.sysid.bench import moved_multisine_recording, multisine_recordings
from rths_nodes.sysid.greybox import FitOptions, fit_greybox, metrics

TRUTH = MotorCableParams()
# A poor prior (e.g. the static ramp stiffness for k_cable): the grid search must find the basin.
PRIOR = replace(TRUTH, viscous_damping=45.0, coulomb_friction=0.15, cable_stiffness=2.5e4,
                motor_stiffness=3.0)


@pytest.fixture(scope='module')
def recordings():
    return multisine_recordings(TRUTH, 1000.0, np.random.default_rng(2024))


@pytest.fixture(scope='module')
def result(recordings):
    return fit_greybox(recordings[:2], PRIOR, FitOptions(progress=False))


@pytest.mark.parametrize('name', ['viscous_damping', 'coulomb_friction', 'cable_stiffness'])
def test_recovers_within_5_percent(result, name):
    assert getattr(result.params, name) == pytest.approx(getattr(TRUTH, name), rel=0.05)
    assert name in result.free


def test_held_out_validation(result, recordings):
    m = metrics(result.params, recordings[2])
    assert m['rmse'] <= 1.55
    assert m['normalized_l2_percent'] <= 0.73
    assert m['rmse'] == pytest.approx(0.27, rel=0.1)    # down to the load-cell noise


def test_grid_then_converged_rounds(result):
    assert result.grid_size == 7 ** 4
    assert result.converged
    last = result.rounds[-1]
    assert last['max_relative_change'] < 1e-3 or set(last['settled']) == set(result.free)


def test_uncertainty_is_consistent(result):
    for n in result.free:
        se = result.se_corrected[n]
        assert 0.0 < se < 0.05 * getattr(result.params, n)
        assert se >= result.se[n] * 0.999                  # correction only inflates
        assert abs(getattr(result.params, n) - getattr(TRUTH, n)) < 5 * se + 0.005 * getattr(
            TRUTH, n)
    c = result.correlation
    np.testing.assert_allclose(c, c.T, atol=1e-12)
    np.testing.assert_allclose(np.diag(c), 1.0, atol=1e-9)
    assert np.all(np.abs(c) <= 1.0 + 1e-9)


def test_motor_stiffness_flagged_with_experiment(result):
    ident = result.identifiability
    assert 'motor_stiffness' in ident['flagged']
    assert 'motor_stiffness' in result.held
    assert result.params.motor_stiffness == PRIOR.motor_stiffness     # held at the prior
    entry = ident['parameters']['motor_stiffness']
    assert 'slack' in entry['experiment'] and 'z' in entry['experiment']
    assert ident['magnitudes']['motor_to_cable'] < 1e-3
    assert ident['parameters']['inertia']['status'] == 'fixed'
    assert 'resonance' in ident['parameters']['inertia']['experiment']


def test_without_encoder_k_cable_is_not_identified(recordings):
    """From f_out alone k_cable enters only through I/k and b/k: flagged, not estimated."""
    short = [r.slice(0, 20000) for r in recordings[:2]]
    for r in short:
        r.theta = None
    res = fit_greybox(short, TRUTH, FitOptions(progress=False, grid_points=3,
                                              free=('viscous_damping', 'coulomb_friction',
                                                    'cable_stiffness')))
    assert not res.use_theta
    assert 'cable_stiffness' in res.identifiability['flagged']
    assert 'encoder' in res.identifiability['parameters']['cable_stiffness']['experiment']


@pytest.fixture(scope='module')
def driven_bench():
    """One 3-period multisine at 500 Hz with the carriage driven at 25 mm, 0.5 Hz."""
    from rths_nodes.sysid.bench import MultisineDesign
    return multisine_recordings(TRUTH, 500.0, np.random.default_rng(7),
                                MultisineDesign(realizations=1, periods=3), z_amplitude=0.025)


def test_repeated_periods_count_once_in_the_standard_errors(driven_bench):
    """The motion repeats with the excitation, and with it the encoder's quantisation error
    (θ's residual correlates 1.0 between periods 2 and 3): three periods of θ carry about one
    period's information.  Counted as independent samples they made the standard errors too
    small (over 8 bench realisations the errors were 1.6 and 2.5 standard errors RMS for τ_c
    and k_motor; 0.95 and 1.3 with the period inflation).  The load cell's noise does not
    repeat."""
    from rths_nodes.sysid.greybox import Problem, period_inflation
    options = FitOptions(progress=False, grid_points=1, keep_unidentifiable=True)
    result = fit_greybox(driven_bench, TRUTH, options)
    problem = Problem(driven_bench, result.params, replace(options, substeps=result.substeps))
    errors = problem.errors([getattr(result.params, n) for n in problem.free])
    theta = np.concatenate([et for _, et in errors])
    force = np.concatenate([ef for ef, _ in errors])
    periods = theta.size / 10000                 # rows after the warm-up ÷ a 20 s period
    assert period_inflation(problem, theta) == pytest.approx(periods, rel=0.1)
    assert period_inflation(problem, force) < 1.1
    white = np.random.default_rng(0).standard_normal(theta.size)
    assert period_inflation(problem, white) < 1.1
    assert result.inflation['theta'] >= period_inflation(problem, theta)


def test_substeps_refined_until_the_estimates_hold(driven_bench, monkeypatch):
    """On a driven-carriage bench (25 mm at 0.5 Hz, 500 Hz) k_motor beside r²·k_cable is
    determined to 0.5 %, finer than the fit's default 2 substeps resolve: held there, it comes
    out about 3 % low, many standard errors from the truth, while the residual sits at the
    noise floor.  The fit doubles its substeps until the discretisation would move no
    estimate by more than SUBSTEP_SHIFT standard errors; the linearised shifts it predicts
    add up to the move the refits make."""
    from rths_nodes.sysid import greybox
    recs = driven_bench
    options = FitOptions(progress=False, grid_points=1, keep_unidentifiable=True)
    refined = fit_greybox(recs, TRUTH, options)
    monkeypatch.setattr(greybox, 'MAX_SUBSTEPS', 2)
    coarse = fit_greybox(recs, TRUTH, options)
    se = refined.se_corrected['motor_stiffness']

    def error_in_se(result):
        return (result.params.motor_stiffness - TRUTH.motor_stiffness) / se

    assert coarse.substeps == 2 and refined.substeps > 2
    assert [c['substeps'] for c in refined.discretisation][:2] == [2, 4]
    assert max(map(abs, refined.discretisation[-1]['shift_in_se'].values())) \
        <= greybox.SUBSTEP_SHIFT
    predicted = sum(c['shift_in_se']['motor_stiffness'] for c in refined.discretisation[:-1])
    assert error_in_se(refined) - error_in_se(coarse) == pytest.approx(predicted, rel=0.2)
    assert error_in_se(coarse) < -5.0
    assert abs(error_in_se(refined)) < 0.5 * abs(error_in_se(coarse))


def test_rounds_reach_the_optimum_from_the_grid_corner():
    """The 3-point grid starts τ_c at prior/10 here; ±20 % per round needs 13 rounds only to
    get back.  With 12 rounds (the old default) the fit stopped on the way: τ_c 6.5 % low and
    b high, 16 and 13 SE off, and was reported as if it had converged.  Now the rounds get
    there (τ_c within 0.2 %; the inertia held 13 % off accounts for the rest), and a fit cut
    short says so."""
    from rths_nodes.sysid.adequacy import assess_form
    truth, rec = moved_multisine_recording(23)
    options = FitOptions(grid_points=3, progress=False)
    result = fit_greybox([rec], MotorCableParams(), options)
    assert result.grid_best['coulomb_friction'] == pytest.approx(0.0401)
    assert result.converged
    for name in ('viscous_damping', 'coulomb_friction'):
        assert getattr(result.params, name) == pytest.approx(getattr(truth, name), rel=0.005)
    short = fit_greybox([rec], MotorCableParams(), replace(options, max_rounds=12))
    assert not short.converged
    assert short.params.coulomb_friction < 0.95 * truth.coulomb_friction
    form = assess_form(short, [rec], replace(options, substeps=short.substeps))
    assert form['verdict'] == 'inadequate'
    assert not form['tests']['converged']['passed']
    assert all(v == f'cannot trust {s}: the fit did not converge' for v, s in
               zip(form['trust'].values(), ('b', 'tau_c', 'k_cable', 'k_motor')))


def test_an_estimate_hostage_to_a_held_parameter_is_not_trusted():
    """The inertia is held at Table 1's 0.0403 while this plant has 0.0460 (+14 %): k_motor
    comes out tens of SE off with a small SE.  Its report says which held value it depends on;
    b and k_cable, which hardly depend on I, stay trusted and within 5 %."""
    from rths_nodes.sysid.adequacy import assess_form
    truth, rec = moved_multisine_recording(11)
    options = FitOptions(grid_points=3, progress=False)
    result = fit_greybox([rec], MotorCableParams(), options)
    assert truth.inertia / MotorCableParams().inertia - 1.0 == pytest.approx(0.141, abs=0.005)
    km = result.params.motor_stiffness - truth.motor_stiffness
    assert abs(km) > 10 * result.se_corrected['motor_stiffness']        # why it matters
    assert abs(result.held_sensitivity['inertia']['motor_stiffness']) > 10
    form = assess_form(result, [rec], replace(options, substeps=result.substeps))
    assert form['verdict'] == 'adequate'
    assert form['trust']['motor_stiffness'].startswith('cannot trust k_motor to 5 %: it '
                                                       'depends on I')
    for name in ('viscous_damping', 'cable_stiffness'):
        assert form['trust'][name].startswith('trusted'), form['trust'][name]
        assert getattr(result.params, name) == pytest.approx(getattr(truth, name), rel=0.05)
