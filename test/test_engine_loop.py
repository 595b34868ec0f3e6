"""The engine's compiled loop (rths_nodes.engine_loop) against the cores stepped one step at
a time, as the nodes step them: the same recording, byte for byte, over the settings that
change what the loop does (radiation model, leads, host latency, predictor order, an
identified plant, the recorder's chunking), and when the run ends early (interlock, mooring
fault, a signal)."""
import pytest

from conftest import config_with
from rths_nodes.engine import CHUNK_STEPS, Engine

VARIANTS = {
    'default': {},
    'constant radiation, relative flow, 1 KB chunks': {
        'wec_body': {'radiation': 'constant', 'viscous.relative_velocity': True},
        'recorder': {'chunk_size': 1024}},
    'leads and the model feed-forward': {
        'rate_transition': {'motion_lead': 0.01},
        'actuator': {'controller.velocity_lead': 0.01, 'controller.model_feedforward': True}},
    'latency beyond an exchange, predictor order 3': {
        'shared': {'host_latency_steps': 7}, 'rate_transition': {'predictor_order': 3}},
    'no latency, an identified plant': {
        'shared': {'host_latency_steps': 0},
        'actuator': {'mechanisms.time_delay.delay': 0.0013,
                     'mechanisms.stribeck_friction.tau_s': 0.05,
                     'mechanisms.stribeck_friction.v_s': 0.2,
                     'mechanisms.slack.length': 0.0}},
}


def _run(tmp_path, name, compiled, duration=2.4, stop_signal=None, **sections):
    config = config_with(clock={'duration': duration}, **sections)
    directory = tmp_path / f'{name}-{compiled}'
    directory.mkdir()
    engine = Engine(config, directory / 'run.mcap', directory, compiled=compiled, trace=True)
    result = engine.run(stop_signal=stop_signal)
    return engine, result, (directory / 'run.mcap').read_bytes()


@pytest.mark.parametrize('variant', list(VARIANTS))
def test_the_compiled_loop_records_the_bytes_of_the_cores_stepped_one_by_one(tmp_path,
                                                                              variant):
    stepped, stepped_result, stepped_bytes = _run(tmp_path, 's', False, **VARIANTS[variant])
    compiled, result, compiled_bytes = _run(tmp_path, 'c', True, **VARIANTS[variant])
    assert compiled.compiled and not stepped.compiled
    assert result.steps == stepped_result.steps == 1200 > CHUNK_STEPS
    assert result.end_reason == stepped_result.end_reason == 'completed'
    assert compiled_bytes == stepped_bytes
    assert result.exchanges == stepped_result.exchanges
    assert (compiled.trace.position == stepped.trace.position).all()
    assert (compiled.trace.f_out == stepped.trace.f_out).all()
    assert [a.force.tolist() for a in compiled.trace.answers] == \
        [a.force.tolist() for a in stepped.trace.answers]


@pytest.mark.parametrize('ending, sections, reason', [
    ('interlock', {'actuator': {'limits.load_cell_rating': 238.0}}, 'safe_stop: force command'),
    ('mooring fault', {'mooring': {'fail_on_tension': 4.2e5}}, 'fault: fairlead tension'),
])
def test_a_run_that_ends_early_ends_on_the_same_step_with_the_same_bytes(tmp_path, ending,
                                                                         sections, reason):
    stepped, stepped_result, stepped_bytes = _run(tmp_path, 's', False, 4.0, **sections)
    compiled, result, compiled_bytes = _run(tmp_path, 'c', True, 4.0, **sections)
    assert result.end_reason.startswith(reason)
    assert CHUNK_STEPS < result.steps == stepped_result.steps < 2000
    assert result.end_reason == stepped_result.end_reason
    assert compiled_bytes == stepped_bytes
    assert len(compiled.trace.answers) == len(stepped.trace.answers)


def test_a_signal_ends_the_compiled_run_after_the_chunk_it_is_in(tmp_path):
    asked = []

    def stop_signal():
        asked.append(1)
        return 'SIGINT' if len(asked) > 2 else None
    engine, result, data = _run(tmp_path, 'c', True, 10.0, stop_signal=stop_signal)
    assert result.end_reason == 'interrupted by SIGINT'
    assert result.steps == 1 + CHUNK_STEPS            # step 0, then one chunk
    from rths_nodes.recording.reader import read_recording
    contents = read_recording(tmp_path / 'c-True' / 'run.mcap')
    assert contents.metadata['rths_run_end'] == {'signal': 'SIGINT', 'steps': str(result.steps)}
    assert len(contents.topics['target/actuator_state']) == result.steps
