"""The reference (monolithic) solution: converged in its step, recorded in the run layout."""
import numpy as np
import pytest

from conftest import config_with
from rths_nodes.cli import main
from rths_nodes.recording.reader import read_recording
from rths_nodes.reference import ReferenceSolution, reference_config
from rths_nodes.topics import ACTUATOR_STATE, BODY_STATE, BODY_WRENCH, FAIRLEAD_FORCE


@pytest.fixture(scope='module')
def solutions(tmp_path_factory):
    config = config_with(clock={'duration': 10.0})
    work = tmp_path_factory.mktemp('reference')
    return {r: ReferenceSolution(config, None, r, work / str(r)).run() for r in (1, 2)}


def rms_change(coarse, fine, about_mean):
    """RMS of coarse − fine (fine sampled at the coarse steps) over the RMS of coarse
    (about its mean when `about_mean`: the tension's fluctuation, not its pretension) [%]."""
    fine = fine[::2][:coarse.size]
    ref = coarse - coarse.mean() if about_mean else coarse
    return 100 * np.sqrt(np.mean((coarse - fine) ** 2) / np.mean(ref ** 2))


def test_halving_the_step_changes_heave_and_tension_by_less_than_half_a_percent(solutions):
    coarse, fine = solutions[1], solutions[2]
    assert coarse.end_reason == fine.end_reason == 'completed'
    assert fine.dt == pytest.approx(coarse.dt / 2)
    assert rms_change(coarse.heave, fine.heave, False) < 0.5
    assert rms_change(coarse.tension, fine.tension, True) < 0.5
    assert np.std(coarse.heave) > 1e-3            # the waves move the body


def test_the_reference_has_no_actuator_and_no_noise(default_config):
    ref = reference_config(default_config, 2)
    shared = ref.sections['/**']
    assert shared['dt_con_ns'] == default_config.sections['/**']['dt_con_ns'] // 2
    assert shared['exchange_every'] == 1 and shared['host_latency_steps'] == 0
    assert all(v == 0.0 for k, v in ref.sections['wec_body'].items() if k.endswith('_noise'))
    with pytest.raises(ValueError, match='divisor'):
        reference_config(default_config, 3)


def test_rths_reference_records_the_run_layout(tmp_path, capsys):
    out = tmp_path / 'ref.mcap'
    assert main(['reference', '--duration', '0.5', '--out', str(out)]) == 0
    assert 'reference:           completed' in capsys.readouterr().out
    contents = read_recording(out)
    counts = {topic: len(data) for topic, data in contents.topics.items()}
    assert counts[BODY_STATE] == counts[BODY_WRENCH] == 250
    assert counts[FAIRLEAD_FORCE] == 251           # the initial force, then one per step
    assert counts.get(ACTUATOR_STATE, 0) == 0
    assert contents.metadata['rths_run']['mode'] == 'reference'
    assert main(['reference', '--duration', '0.5', '--out', str(out)]) == 2   # no overwrite
