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
