"""rths replay republishes every recorded message on its topic, in step order, with its
original bytes; and a six-process graph run verifies clean."""
import re
import subprocess
import sys
from pathlib import Path

import pytest
from graph_tools import isolated_process, listening

from rths_nodes import topics as t
from rths_nodes.config import load_config
from rths_nodes.engine import Engine
from rths_nodes.replay.recording import Recording
from rths_nodes.replay.selection import parse_bound, step_range
from rths_nodes.replay.verify import verify

ROOT = Path(__file__).resolve().parent.parent
STEPS = 300


@pytest.fixture(scope='module')
def domain():
    """A ROS_DOMAIN_ID of this test process only (graph_tools.domain_id), localhost
    discovery."""
    with isolated_process(4) as env:
        yield env


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp('replay') / 'run.mcap'
    Engine(load_config(overrides={'clock': {'duration': STEPS * 0.002}}), path).run()
    return path


def expected(path, topics, first=0, last=None):
    """{topic: [payload, ...]} in step order (file order within a step), by the reader."""
    out = {n: [] for n in topics}
    for k, messages in Recording(path).steps(topics):
        if k >= first and (last is None or k <= last):
            for m in messages:
                out[m.topic].append(m.data)
    return out


def replay_and_listen(path, env, topics, *args, timeout=60):
    """Run `rths replay` and collect what arrives on `topics` (raw bytes)."""
    with listening(topics) as got:
        done = subprocess.run([sys.executable, '-m', 'rths_nodes.cli', 'replay', str(path),
                               '--wait-for-subscribers', '1', '--topics', *topics, *args],
                              env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr
    return got, done.stdout


def test_lockstep_replay_republishes_every_message_bytes_and_order(run, domain):
    topics = [t.STEP, t.BODY_STATE, t.FAIRLEAD_FORCE, t.ACTUATOR_STATE, t.STEP_DONE]
    got, out = replay_and_listen(run, domain, topics, '--lockstep')
    want = expected(run, topics)
    for name in topics:
        assert got[name] == want[name], f'{name}: {len(got[name])} vs {len(want[name])}'
    assert len(got[t.STEP]) == STEPS and 'lock-step' in out


def test_selected_topics_and_range(run, domain):
    topics = [t.FORCE_COMMAND]
    got, out = replay_and_listen(run, domain, topics, '--lockstep', '--start', '50',
                                 '--end', '0.2s')
    assert got[t.FORCE_COMMAND] == expected(run, topics, 50, 100)[t.FORCE_COMMAND]
    assert 'steps 50..100' in out


def test_paced_replay_takes_real_time(run, domain):
    topics = [t.STEP]
    got, out = replay_and_listen(run, domain, topics, '--rate', '2', '--end', '199')
    assert got[t.STEP] == expected(run, topics, 0, 199)[t.STEP]
    wall = float(re.search(r'in ([0-9.]+) s', out).group(1))
    assert wall >= 199 * 0.002 / 2 - 0.01          # 0.4 s of lab time at 2x


@pytest.mark.parametrize('text, step, time_ns', [
    ('250', 250, None), ('0.5s', None, 500_000_000), ('500ms', None, 500_000_000),
    ('1e-3s', None, 1_000_000),
])
def test_parse_bound(text, step, time_ns):
    bound = parse_bound(text)
    assert (bound.step, bound.time_ns) == (step, time_ns)


def test_bounds_by_time_round_inwards_and_bad_bounds_are_refused():
    assert step_range('0.0031s', '0.0079s', 2_000_000) == step_range('2', '3', 2_000_000)
    assert step_range('4ms', '8ms', 2_000_000).first == 2
    assert step_range('4ms', '8ms', 2_000_000).last == 4
    for bad in ('1.5', 'abc', '-3', '2 min'):
        with pytest.raises(ValueError):
            parse_bound(bad)
    with pytest.raises(ValueError, match='comes before'):
        step_range('10', '5', 2_000_000)


def test_graph_run_verifies_clean(domain, tmp_path):
    out = tmp_path / 'graph.mcap'
    done = subprocess.run(['bash', str(ROOT / 'scripts' / 'rths_launch.sh'), '--duration',
                           '0.5', '--out', str(out)], env=domain, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    report = verify(out)
    assert report.ok, report.text()
    assert report.last_step == 249
