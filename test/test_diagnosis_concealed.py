"""Proof on concealed effects: the diagnosis runs blind on truth-plant bench recordings.

A small set, each recording 3 periods of a 2.5 s multisine after the 3 s ramp-in (10.5 s;
Stribeck friction 5 s periods: see STRIBECK):
two nulls whose Table-1 parameters moved (re-estimated, reported as parameter_change,
verdict adequate), a Coulomb friction hidden on top of the nominal τ_c (the same term: a
parameter change, not a mechanism), one strong mechanism the nominal has no term for per
part of the plant (friction: Stribeck; line: cable damping; input: time delay), and an
effect outside the library (verdict unexplained, residual ÷ floor above 1).  The full sweep,
near-limit magnitudes, both generators and pairs, is scripts/concealed_effects_table.py.
"""
from __future__ import annotations

import os

import pytest

from rths_nodes.diagnosis.concealed import Case, MAGNITUDES, write_case
from rths_nodes.diagnosis.families import load_model
from rths_nodes.diagnosis.selection import diagnose
from rths_nodes.motor_model import MotorCableParams

ACTUATOR = os.path.join(os.path.dirname(__file__), '..', 'config', 'actuator.yaml')
PERIOD = 2.5
TABLE1 = MotorCableParams()
FLOOR_BAND = 1.1          # the verdict's floor tolerance (issue 9: ≤ 1.1 × floor)


def _case(name, hidden=None, moving=False, seed=0, **kw):
    return Case(name, hidden or {}, moving, seed, periods=3, period=PERIOD, **kw)


NULLS = {
    'null-moved-fixed': _case('null-moved-fixed', seed=100,
                              moved={'coulomb_friction': 1.15, 'cable_stiffness': 1.05}),
    'null-moved-moving': _case('null-moved-moving', moving=True, seed=101,
                               moved={'viscous_damping': 1.1, 'coulomb_friction': 0.85}),
}
# Stribeck friction on the fixed carriage: with 2.5 s periods the response is not periodic
# yet (stick-slip), the repeated-period floor is 3.5x the load-cell noise and the effect is
# hidden in it (the report warns that the two floor methods disagree); with 5 s periods the
# floor is right.  The true model run through the fitted kernel then still leaves 4.4x / 26x
# the noise in f_out / theta (the kernel's Stribeck integration, not the selection), so the
# verdict is checked against the residual rather than required to be at the floor.
STRIBECK = Case('stribeck-strong-fixed', {'stribeck_friction': MAGNITUDES['stribeck_friction'][1]},
                False, 0, periods=3)
MECHANISMS = {
    'stribeck_friction': STRIBECK,
    'cable_damping': _case('cable_damping-strong-fixed',
                           {'cable_damping': MAGNITUDES['cable_damping'][1]}),
    'time_delay': _case('time_delay-strong-fixed', {'time_delay': MAGNITUDES['time_delay'][1]}),
}
_RESULTS: dict[str, dict] = {}


@pytest.fixture(scope='module')
def report(tmp_path_factory):
    directory = str(tmp_path_factory.mktemp('concealed'))
    family = load_model(ACTUATOR)

    def run(case: Case) -> dict:
        if case.name not in _RESULTS:
            _RESULTS[case.name] = diagnose(family, [family.load(write_case(case, directory))]
                                           )['report']
        return _RESULTS[case.name]
    yield run
    for name, r in _RESULTS.items():
        print(f'\n{name}: {r["verdict"]} findings {[f["mechanism"] for f in r["findings"]]} '
              f'changes {[c["text"] for c in r["parameter_changes"]]} residual/floor '
              f'{r["final"]["residual_over_floor"]}')


def _changes(r):
    return {c['parameter']: c for c in r['parameter_changes']}


def _assert_recovered(change, truth, tolerance):
    """The re-estimate within `tolerance` (relative) of the truth, or within 3 of its own
    standard errors; the reported SE is conditional on the model form and the kernel's
    discretisation and is often far smaller than the bias those leave."""
    err = abs(change['estimate'] - truth)
    assert err <= max(tolerance * abs(truth), 3 * change['standard_error']), (change, truth)


@pytest.mark.parametrize('name', list(NULLS))
def test_null_with_moved_parameters_is_adequate_with_the_changes_listed(report, name):
    case = NULLS[name]
    r = report(case)
    assert r['verdict'] == 'adequate', r['floor_test']
    assert r['findings'] == []
    for out, ratio in r['final']['residual_over_floor'].items():
        # over the output's floor; on the moving carriage the measured z carries its noise
        # into the prediction of theta: the verdict's comparison floor counts it
        carried = max(f['over_output_floor'] for k, f in r['comparison_floor'].items()
                      if k.endswith(f':{out}'))
        assert 0.9 < ratio <= FLOOR_BAND * max(1.0, carried), (out, ratio, carried)
        assert r['floor_test']['outputs'][out]['level']['passes'], r['floor_test']
    changes = _changes(r)
    identifiability = r['baseline']['identifiability']
    for param, factor in case.moved.items():
        truth = getattr(TABLE1, param) * factor
        if param in changes:
            _assert_recovered(changes[param], truth, 0.02)
        else:   # not re-estimated: the report must say why (the data do not determine it)
            assert not identifiability[param]['identifiable'], (param, identifiability)
    assert set(changes) & set(case.moved), changes     # at least one move is found


def test_hidden_coulomb_friction_is_a_parameter_change_not_a_mechanism(report):
    delta = MAGNITUDES['coulomb_friction'][1]['delta_tau_c']
    r = report(_case('coulomb-as-parameter-fixed', {'coulomb_friction': {'delta_tau_c': delta}}))
    assert r['verdict'] == 'adequate', r['floor_test']
    assert r['findings'] == []
    assert 'coulomb_friction' in r['represented_by_nominal']
    _assert_recovered(_changes(r)['coulomb_friction'], TABLE1.coulomb_friction + delta, 0.02)
    assert max(r['final']['residual_over_floor'].values()) <= FLOOR_BAND


@pytest.mark.parametrize('mech', list(MECHANISMS))
def test_strong_mechanism_is_named_and_modelled_to_the_floor(report, mech):
    case = MECHANISMS[mech]
    r = report(case)
    found = [f['mechanism'] for f in r['findings']]
    confusable = {c['mechanism'] for f in r['findings'] for c in f['confusable_with']}
    assert mech in found or mech in confusable, (found, confusable)
    assert len(found) == 1, found                       # no extra term
    if mech in found:
        got = r['findings'][0]['parameters']
        for key, value in case.hidden[mech].items():
            if (mech, key) == ('stribeck_friction', 'v_s'):
                # weakly identifiable: only the few samples near reversals carry it
                assert value / 2 <= got[key]['value'] <= 2 * value, (key, got)
                continue
            assert abs(got[key]['value'] - value) <= 0.4 * abs(value), (key, got)
            if case is not STRIBECK:     # smooth in its parameters: the linearised error holds
                err = abs(got[key]['final_value'] - value)
                assert 0 < got[key]['standard_error'] and err <= 3 * got[key]['standard_error'], \
                    (key, got)
    ratio = max(r['final']['residual_over_floor'].values())
    if case is STRIBECK:     # never adequate; missing_physics only at the floor
        at_floor = r['floor_test']['at_floor']
        assert r['verdict'] == ('missing_physics' if at_floor else 'unexplained'), ratio
        assert at_floor or ratio > FLOOR_BAND, ratio
    else:
        assert r['verdict'] == 'missing_physics', (r['floor_test'], found)
        assert ratio <= FLOOR_BAND, r['final']['residual_over_floor']


def test_effect_outside_the_library_is_unexplained_with_its_share(report):
    """An even distortion of the delivered torque (no library term): never `adequate`;
    `unexplained` with the residual above the floor and a black-box share reported."""
    r = report(_case('torque-distortion-fixed', seed=3, torque_curvature=0.05))
    assert r['verdict'] == 'unexplained', r['floor_test']
    ratio = r['final']['residual_over_floor']
    assert max(ratio.values()) > FLOOR_BAND, ratio
    assert r['unexplained']['black_box']['outputs'], r['unexplained']
    share = max(b['held_out_share'] for b in r['unexplained']['black_box']['outputs'].values())
    assert share > 0.1, r['unexplained']['black_box']


def test_the_sweep_can_be_restricted_to_one_carriage():
    """`scripts/concealed_effects_table.py --carriage moving|fixed`: the quick list's
    recordings of that carriage only, and together the whole list."""
    import sys
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'scripts'))
    import concealed_effects_table as sweep

    def rows(*argv):
        jobs = sweep.job_list(sweep.arguments(['--quick', *argv]))
        return jobs, sorted((j.generator, j.case.name, j.law) for j in jobs)
    moving, moving_rows = rows('--carriage', 'moving')
    fixed, fixed_rows = rows('--carriage', 'fixed')
    assert all(j.case.moving for j in moving) and not any(j.case.moving for j in fixed)
    assert len(moving) == 16                 # 6 cases on both generators, 4 independent-only
    assert sorted(moving_rows + fixed_rows) == rows()[1]
    seeds, _ = rows('--only', 'stribeck_friction', '--seeds', '0', '3', '5',
                    '--generator', 'independent')
    assert [(j.case.name, j.case.seed) for j in seeds] == [
        (f'stribeck_friction-strong-fixed-s{s}', s) for s in (0, 3, 5)]
    assert {sweep.label(j) for j in seeds} == {'stribeck_friction-strong-fixed'}
    # the separating experiment of slack and the hardening: their records with the ramp-in
    # ... and of the delay and b: a multisine to 15 Hz
    separating = [j for j in fixed if j.separating]
    assert sorted(j.case.name for j in separating) == [
        'slack-strong-fixed-s0-ramp', 'stiffness_hardening-strong-fixed-s0-ramp',
        'time_delay-strong-fixed-s1-to-15-Hz']
    assert [j.top_line for j in separating if not j.record_ramp] == [15.0]
    assert all(j.generator == 'independent' for j in separating)
    assert not {sweep.label(j) for j in separating} & {sweep.label(j) for j in fixed
                                                       if not j.separating}


def test_the_sweep_counts_the_separating_experiments_apart_from_the_strong_effects():
    """A tie on the settled record (the hardening named `slack`) is one strong effect not
    named; the ramp-in record of the same plant is counted on its own goal line."""
    import sys
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'scripts'))
    import concealed_effects_table as sweep

    def result(case, found, separating):
        return {'generator': 'independent', 'case': case, 'truth': ['stiffness_hardening'],
                'found': found, 'as_parameter': [], 'verdict': 'missing_physics',
                'worst_over_floor': 1.0, 'rmse_over_floor': 1.0, 'separating': separating}
    text = sweep.goals([result('stiffness_hardening-strong-fixed-s0', ['slack'], False),
                        result('stiffness_hardening-strong-fixed-s0-ramp',
                               ['stiffness_hardening'], True)])
    assert 'strong effects in the library named: 0/1' in text
    assert 'named alone and ≤ 1.1 on every output 1/1' in text


def test_the_sweep_counts_a_residual_at_the_plant_own_level(tmp_path):
    """A final θ above 1.1× its floor counts as reached where the plant's own model leaves as
    much on the same held-out data (a fixed carriage's encoder), and not where the plant's
    own model is at the floor or where there is no such model; the plant's own figure is over
    the floor the verdict tests (on a moving carriage θ's holds the carriage's noise)."""
    import sys
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'scripts'))
    import concealed_effects_table as sweep

    def result(final, own):
        return {'worst_over_floor': max(final.values()), 'rmse_over_floor': final['f_out'],
                'tested_over_floor': final, 'own_over_floor': own}
    assert sweep.at_floor_or_own(result({'f_out': 1.0, 'theta': 1.17}, {'f_out': 1.0,
                                                                        'theta': 1.30}))
    assert sweep.at_floor_or_own(result({'f_out': 1.0, 'theta': 1.21}, {'f_out': 1.0,
                                                                        'theta': 1.209}))
    assert not sweep.at_floor_or_own(result({'f_out': 1.0, 'theta': 1.3}, {'f_out': 1.0,
                                                                           'theta': 0.9}))
    assert not sweep.at_floor_or_own(result({'f_out': 1.0, 'theta': 1.3}, {}))
    assert sweep.at_floor_or_own(result({'f_out': 1.0, 'theta': 1.05}, {}))
    family = load_model(ACTUATOR)
    law = sweep.Job('independent', Case('tanh-fixed-s210', {}, False, 210), law='tanh')
    assert sweep.plant_model(law, family) is None
    job = sweep.Job('independent', Case('stribeck', {'stribeck_friction': {'tau_s': 0.5,
                                                                           'v_s': 0.005}},
                                        False, 4))
    nominal, mechanisms = sweep.plant_model(job, family)
    from rths_nodes.validation import truth_plant as tp
    assert nominal['viscous_damping'] == tp.moved_parameters(4)['viscous_damping']
    assert mechanisms == {'stribeck_friction': {'tau_s': 0.5, 'v_s': 0.005}}
    # on that recording the plant's own θ is 1.30× its floor held out (session 22's sweep),
    # f_out at it: the figure a diagnosed model is judged against beside 1.1
    from rths_nodes.diagnosis import selection
    split = selection.split_data(family, [family.load(sweep.write_job(job, str(tmp_path)))],
                                 None)
    own = sweep.own_over_floor(job, family, split)
    assert own['theta'] == pytest.approx(1.30, abs=0.01) and own['f_out'] < 1.05
    assert sweep.own_over_floor(law, family, split) == {}
    # a moving carriage: over θ's own noise floor the plant's own model is 2.3x (the noise
    # the measured carriage carries into θ), over the floor the verdict tests about 1
    job = sweep.Job('independent', Case('null-moving-s100', {}, True, 100))
    split = selection.split_data(family, [family.load(sweep.write_job(job, str(tmp_path)))],
                                 None)
    model = sweep.plant_model(job, family)
    assert selection.residual_over_floor(
        selection.normalised_residuals(family, split.validation, split, *model))['theta'] > 2
    assert max(sweep.own_over_floor(job, family, split).values()) < 1.1
