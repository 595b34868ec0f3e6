"""rths replay --verify: a run verifies clean; a run recorded with a changed parameter is caught
at the first affected step, topic and field."""
import pytest
import yaml

from rths_nodes import cli
from rths_nodes.config import load_config
from rths_nodes.engine import Engine
from rths_nodes.recording.cdr import stamp_and_step
from rths_nodes.recording.reader import read_messages
from rths_nodes.replay.verify import OUTPUTS, first_field_difference, verify

DURATION = 1.0          # [s] lab, 500 steps
DEFAULT_GAIN = load_config().sections['actuator']['controller.feedback_gain']


def record(path, **sections):
    overrides = {'clock': {'duration': DURATION}, **sections}
    Engine(load_config(overrides=overrides), path).run()
    return path


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp('verify')
    return {
        'default': record(d / 'default.mcap'),
        'gain': record(d / 'gain.mcap', actuator={'controller.feedback_gain':
                                                  DEFAULT_GAIN * 1.5 + 0.5}),
        'order': record(d / 'order.mcap', rate_transition={'predictor_order': 3}),
    }


def first_raw_difference(a, b, topics):
    """Oracle independent of verify: the first (step, topic) of `topics` whose payload differs
    between two recordings, comparing bytes in step order."""
    def by_step(path):
        out = {}
        for topic, _, payload in read_messages(path, topics):
            out.setdefault((stamp_and_step(payload)[1], topic), []).append(payload)
        return out
    pa, pb = by_step(a), by_step(b)
    for key in sorted(set(pa) | set(pb)):
        if pa.get(key) != pb.get(key):
            return key
    return None


def override_file(tmp_path, node, key, value):
    path = tmp_path / f'{node}.yaml'
    path.write_text(yaml.safe_dump({node: {'ros__parameters': {key: value}}}))
    return path


def test_engine_run_verifies_clean(runs):
    report = verify(runs['default'])
    assert report.ok, report.text()
    assert [r.node for r in report.results] == ['wec_body', 'rate_transition', 'mooring',
                                                'actuator']
    assert all(r.steps > 0 and r.messages > 0 for r in report.results if r.node != 'mooring')
    assert report.last_step == int(DURATION / 0.002) - 1
    assert cli.main(['replay', '--verify', str(runs['default'])]) == 0


@pytest.mark.parametrize('run, node, key, value, field', [
    ('gain', 'actuator', 'controller.feedback_gain', DEFAULT_GAIN, 'tau_in'),
    ('order', 'rate_transition', 'predictor_order', 2, 'force'),
])
def test_changed_parameter_caught_at_first_affected_step(runs, tmp_path, run, node, key, value,
                                                         field):
    # the same run with the parameter as in `default` is what verification re-executes
    step, topic = first_raw_difference(runs['default'], runs[run], OUTPUTS[node])
    override = override_file(tmp_path, node, key, value)
    report = verify(runs[run], overrides=[override])
    assert not report.ok
    assert any(key in change for change in report.config_changes)
    first = report.first_difference()
    assert (first.node, first.step, first.topic) == (node, step, topic)
    assert first.field.split('[')[0].split('.')[0] == field
    assert first.recorded != first.reproduced
    # only the node whose parameter changed differs: the others see recorded inputs
    assert [r.node for r in report.results if not r.identical] == [node]
    assert f'step {step}, topic {topic}' in report.text()


def test_cli_reports_first_difference_and_exits_non_zero(runs, tmp_path, capsys):
    override = override_file(tmp_path, 'actuator', 'controller.feedback_gain', DEFAULT_GAIN)
    code = cli.main(['replay', '--verify', str(runs['gain']), '--node', 'actuator',
                     '--config', str(override)])
    out = capsys.readouterr().out
    assert code == 1
    assert 'FAILED: first difference at step' in out and 'field tau_in' in out
    assert 'wec_body' not in out                     # --node limits the check


def test_verify_against_the_recorded_parameter_is_clean(runs, tmp_path):
    gain = DEFAULT_GAIN * 1.5 + 0.5
    override = override_file(tmp_path, 'actuator', 'controller.feedback_gain', gain)
    assert verify(runs['gain'], ['actuator'], [override]).ok


def test_unknown_node_and_bad_override_are_clear_errors(runs, tmp_path, capsys):
    assert cli.main(['replay', '--verify', str(runs['default']), '--node', 'clock']) == 2
    assert "not a node with a numerical core" in capsys.readouterr().err
    bad = override_file(tmp_path, 'actuator', 'controller.no_such_gain', 1.0)
    assert cli.main(['replay', '--verify', str(runs['default']), '--config', str(bad)]) == 2
    assert 'controller.no_such_gain' in capsys.readouterr().err


def test_first_field_difference_names_the_element():
    from rths_interfaces.msg import BodyState
    a, b = BodyState(), BodyState()
    b.position[4] = 1e-9
    assert first_field_difference(a, b) == ('position[4]', 0.0, 1e-9)
    b = BodyState()
    b.header.stamp.nanosec = 2
    assert first_field_difference(a, b)[0] == 'header.stamp.nanosec'
    assert first_field_difference(a, BodyState())[0] == ''
