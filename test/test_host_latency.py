"""Lock-step host latency from 0 to N − 1 and beyond: each answer enters exactly
host_latency_steps after its exchange, deterministically, the predictor extrapolating over
the answers not yet used."""
import numpy as np
import pytest

from conftest import config_with
from rths_nodes.engine import Engine
from rths_nodes.predictor import PHASE_CORRECT
from rths_nodes.recording.reader import read_recording
from rths_nodes.topics import FORCE_COMMAND

N = 5


def commands(path):
    return read_recording(path, [FORCE_COMMAND]).topics[FORCE_COMMAND].columns()


@pytest.mark.parametrize('latency', [0, 4, 5, 7, 11])
def test_answers_enter_latency_steps_after_their_exchange(latency, tmp_path):
    config = config_with(clock={'duration': 1.0}, shared={'host_latency_steps': latency})
    paths = []
    for name in ('a', 'b'):
        result = Engine(config, tmp_path / f'{name}.mcap', tmp_path / name).run()
        assert result.end_reason == 'completed'
        paths.append(tmp_path / f'{name}.mcap')
    assert (tmp_path / 'a.mcap').read_bytes() == (tmp_path / 'b.mcap').read_bytes()
    cmd = commands(paths[0])
    k = cmd['step']
    used = np.where(k >= latency, ((k - latency) // N + 1) * N, 0)
    assert np.array_equal(cmd['latest_target_step'], used)
    # the corrector needs the answer within the integration step: never from N on
    assert np.any(cmd['phase'] == PHASE_CORRECT) == (latency < N)


def test_a_longer_latency_changes_the_commands_not_the_motion_much(tmp_path):
    runs = {}
    for latency in (2, 7):
        config = config_with(clock={'duration': 4.0}, shared={'host_latency_steps': latency})
        Engine(config, tmp_path / f'{latency}.mcap', tmp_path / str(latency)).run()
        runs[latency] = commands(tmp_path / f'{latency}.mcap')['f_tot']
    assert not np.array_equal(runs[2], runs[7])
    swing = np.std(runs[2])
    assert np.sqrt(np.mean((runs[2] - runs[7]) ** 2)) < 0.5 * swing


@pytest.mark.graph
def test_the_node_graph_gives_the_engines_bytes_with_a_latency_beyond_an_exchange(tmp_path,
                                                                                  ros_env):
    from graph_tools import launch, payloads
    from rths_nodes.config import CONFIG_DIR
    extra = tmp_path / 'latency.yaml'
    extra.write_text("/**:\n  ros__parameters:\n    host_latency_steps: 7\n")
    out = tmp_path / 'graph.mcap'
    proc = launch(out, ros_env, '--duration', 1, '--config', CONFIG_DIR / 'default.yaml',
                  '--config', extra)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    engine = tmp_path / 'engine.mcap'
    Engine(config_with(clock={'duration': 1.0}, shared={'host_latency_steps': 7}), engine,
           tmp_path / 'md').run()
    assert payloads(out) == payloads(engine)


def test_the_core_holds_the_last_command_when_asked(default_config):
    from rths_nodes.rate_transition import MooringAnswer, RateTransition
    from rths_nodes.predictor import PHASE_HOLD, PHASE_PREDICT
    core = RateTransition.from_config(default_config)
    core.receive(MooringAnswer(0, 0, 0, np.array([0.0, 0.0, 4.0e5])))
    first = core.command(0)
    assert not core.is_late(1)                    # the first answer is due at step 2
    assert core.is_late(2) and core.scheduled_target(2) == N
    held = core.command(2, hold=True)
    assert held.phase == PHASE_HOLD and np.array_equal(held.force, first.force)
    core.receive(MooringAnswer(0, 0, N, np.array([0.0, 0.0, 4.1e5])))
    assert not core.is_late(3) and core.command(3).phase != PHASE_HOLD
    assert core.is_late(7) and core.command(7).phase == PHASE_PREDICT


@pytest.mark.graph
@pytest.mark.parametrize('policy', ['predict', 'hold', 'wait'])
def test_a_late_host_in_real_time_is_handled_as_configured(policy, tmp_path, ros_env):
    """A host 8 ms slow per exchange (answers ~4 steps after the exchange instead of 2)."""
    from graph_tools import launch
    from rths_nodes.config import CONFIG_DIR
    from rths_nodes.predictor import PHASE_HOLD
    from rths_nodes.recording.reader import read_recording
    from rths_nodes.topics import EVENT
    extra = tmp_path / 'slow_host.yaml'
    extra.write_text(f"rate_transition:\n  ros__parameters:\n    late_host: {policy}\n"
                     "mooring:\n  ros__parameters:\n    added_delay: 0.008\n")
    out = tmp_path / 'rt.mcap'
    proc = launch(out, ros_env, '--duration', 1.5, '--mode', 'realtime', '--host-target',
                  '--config', CONFIG_DIR / 'default.yaml', '--config', extra)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    contents = read_recording(out, [FORCE_COMMAND, EVENT])
    timing = [e for e in contents.topics[EVENT].decoded()
              if e.kind == 'timing' and e.node == 'rate_transition'][0]
    fields = dict(item.split('=') for item in timing.reason.split())
    assert fields['late_host'] == policy and int(fields['host_late_steps']) > 20
    cmd = contents.topics[FORCE_COMMAND].columns()
    k = cmd['step']
    scheduled = np.where(k >= 2, ((k - 2) // N + 1) * N, 0)
    late = cmd['latest_target_step'] < scheduled
    from rths_nodes.run_metrics import host_timing
    shown = host_timing(out)                      # what rths metrics shows
    assert shown['commands_without_their_answer'] == int(late.sum())
    assert shown['host_late_steps'] == int(fields['host_late_steps'])
    assert shown['late_host'] == policy and 'overruns' in shown
    if policy == 'wait':
        assert not late.any()                     # no step was commanded without its answer
    else:
        assert late.sum() > 20
        # every late step held, or none; but before the first answer after MoorDyn's initial
        # one has arrived there is nothing to predict from, and the predictor holds the
        # initial force whatever the policy (how many such steps depends on the host's start)
        answered = late & (cmd['latest_target_step'] > 0)
        assert answered.sum() > 20
        held = cmd['phase'][answered if policy == 'predict' else late] == PHASE_HOLD
        assert held.all() if policy == 'hold' else not held.any()
