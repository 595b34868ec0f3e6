"""The node graph as six processes: determinism against the engine, faults, shutdown."""
import os
import signal

import pytest

from conftest import config_with
from graph_tools import (ROOT, isolated_env, launch, node_processes, payloads, signal_group,
                         wait_for)
from rths_nodes.engine import Engine
from rths_nodes.recording.reader import read_messages
from rths_nodes.summary import summarize
from rths_nodes.topics import BODY_STATE, DATA_TOPICS, EVENT, STEP, STEP_DONE

pytestmark = pytest.mark.graph


@pytest.fixture(scope='module')
def two_graph_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp('graph')
    temporary = base / 'tmp'            # the nodes' temporary files (TMPDIR)
    temporary.mkdir()
    env = dict(isolated_env(1), TMPDIR=str(temporary))
    runs = []
    for name in ('a', 'b'):
        proc = launch(base / f'{name}.mcap', env, '--duration', 2, '--seed', 3)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert 'ended during the run' not in proc.stderr    # nodes ending after the end
        runs.append(base / f'{name}.mcap')
    return runs, base


def test_a_graph_run_leaves_no_temporary_files_behind(two_graph_runs):
    """MoorDyn's working directory (its copy of the input, its log and output) goes with
    the mooring node: two runs, nothing left (it had been one directory per run)."""
    _, base = two_graph_runs
    assert list((base / 'tmp').iterdir()) == []


def test_graph_and_engine_give_bit_identical_payloads(two_graph_runs):
    (a, _), base = two_graph_runs
    result = Engine(config_with(clock={'duration': 2.0}, shared={'seed': 3}),
                    base / 'engine.mcap', base / 'md').run()
    assert result.end_reason == 'completed'
    graph, engine = payloads(a), payloads(base / 'engine.mcap')
    assert set(graph) == set(engine)
    for topic in engine:
        assert len(graph[topic]) == len(engine[topic]), topic
        assert graph[topic] == engine[topic], topic
    assert len(graph[BODY_STATE]) == 1000


def test_what_the_readme_says_is_identical_across_layouts_is(two_graph_runs):
    """README, "Timing and determinism": every data topic holds the same payloads in the same
    order as recorded (no sorting), and the files have the same channels; only the
    interleaving of topics, rths/step_done, the events and the metadata may differ."""
    (a, _), base = two_graph_runs
    engine = base / 'engine_order.mcap'
    Engine(config_with(clock={'duration': 2.0}, shared={'seed': 3}), engine, base / 'md2').run()

    def as_recorded(path):
        seq = {}
        for topic, _, payload in read_messages(path):
            seq.setdefault(topic, []).append(payload)
        return seq
    graph, alone = as_recorded(a), as_recorded(engine)
    assert set(graph) == set(alone)
    for topic in DATA_TOPICS:
        assert graph[topic] == alone[topic], topic
    assert set(graph) - set(DATA_TOPICS) <= {STEP, STEP_DONE, EVENT}
    assert graph[STEP] == alone[STEP]


def test_two_graph_runs_with_the_same_seed_are_identical(two_graph_runs):
    (a, b), _ = two_graph_runs
    assert payloads(a) == payloads(b)


def test_a_different_seed_changes_the_waves(two_graph_runs, tmp_path):
    _, base = two_graph_runs
    other = Engine(config_with(clock={'duration': 2.0}, shared={'seed': 4}),
                   tmp_path / 'seed4.mcap', tmp_path).run()
    assert other.end_reason == 'completed'
    assert payloads(tmp_path / 'seed4.mcap', [BODY_STATE]) != \
        payloads(base / 'engine.mcap', [BODY_STATE])


def test_summary_reports_the_run(two_graph_runs):
    (a, _), _ = two_graph_runs
    s = summarize(a)
    assert s.steps == 1000 and s.simulated_time == pytest.approx(2.0)
    assert s.wall_time and s.wall_time > 0
    assert 150 < s.tension_lab[0] < 300
    assert s.tension_full[0] == pytest.approx(s.tension_lab[0] * 12 ** 3 * 1.025)


def events(path):
    from rclpy.serialization import deserialize_message
    from rths_interfaces.msg import RunEvent
    return [deserialize_message(p, RunEvent) for _, _, p in read_messages(path, [EVENT])]


def steps_recorded(path):
    """Body states readable in a (possibly still growing) recording."""
    import warnings
    from rths_nodes.recording.reader import RecordingError
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            return len(payloads(path, [BODY_STATE]).get(BODY_STATE, []))
    except RecordingError:
        return 0


@pytest.mark.parametrize('layout, victim', [((), 'actuator'), (('--host-target',), 'mooring')],
                         ids=['six-processes', 'host-target'])
def test_a_node_that_dies_stops_the_run_naming_it(tmp_path, ros_env, layout, victim):
    out = tmp_path / 'dies.mcap'
    proc = launch(out, ros_env, '--duration', 300, *layout, wait=False)
    params = str(tmp_path / 'dies_logs' / 'parameters.yaml')
    assert wait_for(lambda: out.exists() and steps_recorded(out) > 0, 60, 0.5), \
        'the run never started'
    process = [p for p in node_processes(params)
               if f'rths_nodes/{victim}' in open(f'/proc/{p}/cmdline').read()]
    os.kill(process[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1
    faults = [e for e in events(out) if e.kind == 'fault']
    # the dead node alone, with how its process ended
    assert faults and faults[0].reason == f"{victim}'s process ended (killed by signal 9 " \
        "(SIGKILL))", faults[0].reason
    # every step before the fault is in the file
    assert steps_recorded(out) >= faults[0].step
    assert victim in stdout
    # the launcher saw which process ended and how, and names it alone
    assert f'{victim} ended during the run (killed by signal 9 (SIGKILL))' in stderr
    assert f"the run ended because {victim}'s process ended" in stderr
    assert wait_for(lambda: not node_processes(params), 10)


@pytest.mark.parametrize('payload', [b'\x00\x01\x00\x00garbage!', b'\x00\x00\x00\x00'],
                         ids=['truncated', 'big-endian'])
def test_a_malformed_message_stops_the_run_naming_it(tmp_path, ros_env, monkeypatch,
                                                     payload):
    """Bytes from outside on the actuator's command topic that are no ForceCommand: the
    first of its readers to get them (the actuator, the recorder, or the clock, which takes
    the command as the rate transition's report) refuses them with a fault naming the topic,
    the run ends cleanly, the file is whole."""
    import rclpy
    from rths_nodes.nodes.common import LOOP_QOS
    from rths_nodes.topics import FORCE_COMMAND, TOPICS, message_class
    out = tmp_path / 'bad.mcap'
    proc = launch(out, ros_env, '--duration', 60, wait=False)
    assert wait_for(lambda: out.exists() and steps_recorded(out) > 0, 60, 0.5), \
        'the run never started'
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    try:
        node = rclpy.create_node('vandal', context=context)
        pub = node.create_publisher(message_class(TOPICS[FORCE_COMMAND].type_name),
                                    FORCE_COMMAND, LOOP_QOS)
        assert wait_for(lambda: pub.get_subscription_count() >= 2, 10), 'no match'
        pub.publish(payload)
        pub.wait_for_all_acked()
        stdout, _ = proc.communicate(timeout=60)
    finally:
        rclpy.try_shutdown(context=context)
    assert proc.returncode == 1, stdout
    faults = [e for e in events(out) if e.kind == 'fault']
    assert faults[0].node in ('actuator', 'recorder', 'clock'), faults
    assert f'rejected a message on {FORCE_COMMAND} ({len(payload)} bytes)' in faults[0].reason
    assert 'fault' in stdout and 'incomplete' not in stdout
    assert [e for e in events(out) if e.kind == 'end']


def test_a_moordyn_failure_stops_the_run_with_its_message(tmp_path, ros_env):
    tether = (tmp_path / 'tether.moordyn.txt')
    from rths_nodes.config import CONFIG_DIR
    tether.write_text((CONFIG_DIR / 'tether.moordyn.txt').read_text())
    variant = tmp_path / 'weak.yaml'
    variant.write_text('mooring:\n  ros__parameters:\n    fail_on_tension: 4.2e+5\n')
    out = tmp_path / 'md.mcap'
    proc = launch(out, ros_env, '--duration', 20, '--config',
                  CONFIG_DIR / 'default.yaml', '--config', variant)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    faults = [e for e in events(out) if e.kind == 'fault']
    assert faults[0].node == 'mooring' and 'fail_on_tension' in faults[0].reason
    assert 'fault in mooring' in proc.stdout


@pytest.mark.parametrize('layout', [(), ('--composed',), ('--host-target',)],
                         ids=['six-processes', 'one-process', 'host-target'])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGKILL], ids=['ctrl-c', 'kill'])
def test_interrupt_or_kill_leaves_no_orphans_and_a_readable_mcap(tmp_path, ros_env, sig,
                                                                 layout):
    out = tmp_path / 'stop.mcap'
    proc = launch(out, ros_env, '--duration', 300, *layout, wait=False)
    params = str(tmp_path / 'stop_logs' / 'parameters.yaml')
    assert wait_for(lambda: out.exists() and steps_recorded(out) > 200, 60, 0.5)
    launcher_only = sig == signal.SIGKILL
    if launcher_only:
        os.kill(proc.pid, sig)          # the launcher dies; the nodes must notice
    else:
        signal_group(proc, sig)         # Ctrl-C in the terminal reaches the whole group
    proc.communicate(timeout=60)
    assert wait_for(lambda: not node_processes(params), 20), 'orphan node processes'
    n = steps_recorded(out)
    assert n > 200
    # the recorder closed the file properly: a complete MCAP with its summary section
    from mcap.reader import make_reader
    with open(out, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics.message_count > 5 * n
    # and it says the run was interrupted, by which signal (the launcher's death reaches the
    # nodes as SIGTERM)
    assert summarize(out).end_reason.startswith(
        'interrupted by ' + ('SIGTERM' if launcher_only else 'SIGINT'))


def test_real_time_priority_puts_every_node_under_sched_fifo(tmp_path, ros_env):
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except PermissionError:
        pytest.skip('this machine does not let us use SCHED_FIFO')
    out = tmp_path / 'fifo.mcap'
    proc = launch(out, ros_env, '--duration', 6, '--mode', 'realtime', '--rt-priority', 7,
                  wait=False)
    params = str(tmp_path / 'fifo_logs' / 'parameters.yaml')
    # steps recorded: every node is running (not chrt a moment before it sets the policy)
    assert wait_for(lambda: out.exists() and steps_recorded(out) > 0, 30, 0.2), \
        'the run never started'
    assert len(node_processes(params)) == 6
    policies = {pid: (os.sched_getscheduler(pid), os.sched_getparam(pid).sched_priority)
                for pid in node_processes(params)}
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stdout + stderr
    assert set(policies.values()) == {(os.SCHED_FIFO, 7)}, policies


def test_the_launcher_shows_the_progress_of_a_run(tmp_path, ros_env):
    often = tmp_path / 'often.yaml'
    often.write_text('clock:\n  ros__parameters:\n    progress_every: 0.05\n')
    proc = launch(tmp_path / 'p.mcap', ros_env, '--duration', 2, '--config',
                  ROOT / 'config' / 'default.yaml', '--config', often)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.splitlines() if ' of 1000 (' in line]
    assert lines and all(line.startswith('rths_launch: step ') for line in lines), proc.stderr
    steps = [int(line.split()[2]) for line in lines]
    assert steps == sorted(steps) and 'x real time' in lines[-1]


@pytest.mark.parametrize('layout', [(), ('--composed',), ('--host-target',)],
                         ids=['six-processes', 'one-process', 'host-target'])
def test_realtime_mode_paces_steps_at_the_control_rate(tmp_path, ros_env, layout):
    out = tmp_path / 'rt.mcap'
    proc = launch(out, ros_env, '--duration', 1, '--mode', 'realtime', *layout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    timing = [e for e in events(out) if e.kind == 'timing' and e.node == 'clock'][0]
    fields = dict(item.split('=') for item in timing.reason.split())
    assert float(fields['wall_time_s']) >= 0.998 * (int(fields['steps']) - 1) * 0.002
    # the CPU the clock's process used meanwhile: some, and no more than every core's
    assert 0 < float(fields['process_cpu_s']) <= os.cpu_count() * float(fields['wall_time_s'])
    assert 'overruns' in fields
    # an overrun, if any, is an event of its own
    assert len([e for e in events(out) if e.kind == 'overrun']) == int(fields['overruns'])
    # the host's answers were used when they arrived, and how late that was is recorded
    host = [e for e in events(out) if e.kind == 'timing' and e.node == 'rate_transition'][0]
    latency = dict(item.split('=') for item in host.reason.split())
    assert 0 <= int(latency['host_latency_steps_min']) <= int(latency['host_latency_steps_max'])
    # the barrier holds the target until the host has reported exchange j by step jN + N - 1;
    # the answer itself travels on another topic and may reach the rate transition later on
    # a busy machine: 10 steps (two exchange periods) were measured twice while the other
    # test worker ran diagnoses, never on an idle machine or beside two CPU hogs; three
    # periods late would mean the answers queue up
    assert int(latency['host_latency_steps_max']) < 3 * 5 and int(latency['exchanges']) >= 90


@pytest.mark.parametrize('split', [('--composed',), ('--composed', '--dds'),
                                   ('--host-target',)],
                         ids=['one-process', 'one-process-dds', 'host-target'])
def test_every_split_of_the_graph_gives_the_same_bytes(two_graph_runs, tmp_path, ros_env,
                                                       split):
    (a, _), _ = two_graph_runs
    out = tmp_path / 'split.mcap'
    proc = launch(out, ros_env, '--duration', 2, '--seed', 3, *split)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert payloads(out) == payloads(a)
