"""Every reader shares one MCAP reader: a cut file gives its readable prefix, the same warning
and the same exit status from every command; arguments are checked before any reading; an
interrupted run's summary says so."""
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from graph_tools import isolated_env
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message

from rths_nodes import cli
from rths_nodes import topics as t
from rths_nodes.recording import reader
from rths_nodes.recording.reader import (EXIT_CUT_SHORT, TruncatedRecordingWarning,
                                         read_recording, read_ros2_messages)
from rths_nodes.recording.steps import StepAccount
from rths_nodes.recording.writer import RunWriter
from rths_nodes.replay.stats import inspect
from rths_nodes.summary import summarize

from conftest import STEPS   # and its 600-step `run` fixture, small chunks

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope='module')
def cut(run):
    data = run.read_bytes()
    path = run.with_name('cut.mcap')
    path.write_bytes(data[:len(data) // 2])
    return path


def prefix_counts(path):
    """Oracle independent of rths: messages per topic that the mcap library's stream reader
    gets out of a file before it fails."""
    channels, counts = {}, {}
    with open(path, 'rb') as stream:
        try:
            for record in StreamReader(stream, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    topic = channels[record.channel_id]
                    counts[topic] = counts.get(topic, 0) + 1
        except Exception:   # noqa: BLE001  the point where the cut file stops being readable
            pass
    return counts


def shell(args, env=None):
    done = subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=300)
    return done.returncode, done.stdout, done.stderr


def test_the_prefix_is_what_an_independent_reader_gets(run, cut):
    with pytest.warns(TruncatedRecordingWarning) as caught:
        contents = read_recording(cut)
    assert len(caught) == 1 and contents.cut
    counts = {n: len(d) for n, d in contents.topics.items() if len(d)}
    assert counts == prefix_counts(cut)
    assert 0 < sum(counts.values()) < sum(prefix_counts(run).values())
    whole = read_recording(run)
    assert not whole.cut and whole.warning is None
    for topic, data in contents.topics.items():        # a true prefix, byte for byte
        assert data.payloads() == whole.topics[topic].payloads()[:len(data)]


def test_every_command_warns_alike_and_exits_non_zero_on_a_cut_file(cut, tmp_path):
    expected = read_recording(cut, warn=False)
    warning = f'rths: warning: {expected.warning}'
    last = expected.last_complete_step()
    assert 0 < last < STEPS - 1 and f'the last complete step is {last} ' in warning
    prefix = prefix_counts(cut)
    env = isolated_env(2)
    commands = {
        'inspect': ['rths_nodes.cli', 'inspect', str(cut)],
        'verify': ['rths_nodes.cli', 'replay', '--verify', str(cut)],
        'republish': ['rths_nodes.cli', 'replay', str(cut), '--lockstep', '--topics',
                      t.BODY_STATE],
        'summary': ['rths_nodes.cli.summary', str(cut)],
    }
    out = {}
    for name, args in commands.items():
        code, stdout, stderr = shell(args, env)
        assert code == EXIT_CUT_SHORT, (name, stdout, stderr)
        assert [line for line in stderr.splitlines() if 'warning' in line] == [warning], name
        assert 'Traceback' not in stderr
        out[name] = stdout
    assert f'last complete step {last}' in out['inspect']
    assert f'verify {cut}: steps 0..{last}' in out['verify'] and 'OK' in out['verify']
    assert f'replayed {prefix[t.BODY_STATE]} messages of 1 topics' in out['republish']
    assert f'steps:               {prefix[t.BODY_STATE]}' in out['summary']
    assert 'cut short' in out['summary']


def test_the_bench_readers_api_reads_the_prefix_with_the_same_warning(cut):
    """What rths sysid / diagnose read through (bench_io): the drop-in for mcap_ros2."""
    expected = read_recording(cut, warn=False)
    with pytest.warns(TruncatedRecordingWarning) as caught:
        with open(cut, 'rb') as stream:
            got = [m for m in read_ros2_messages(stream) if m.channel.topic == t.ACTUATOR_STATE]
    assert [str(w.message) for w in caught] == [expected.warning]
    assert len(got) == prefix_counts(cut)[t.ACTUATOR_STATE]
    assert [m.ros_msg.step for m in got] == list(range(len(got)))

    @reader.reports_cut_files
    def command():
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            list(read_ros2_messages(cut))
        return 0
    assert command() == EXIT_CUT_SHORT


def test_a_whole_file_gives_no_warning_and_exit_zero(run):
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        read_recording(run)

    @reader.reports_cut_files
    def command():
        read_recording(run)
        return 0
    assert command() == 0


@pytest.mark.parametrize('args, names', [
    (['--export', '{file}/sub/x.csv'], '{file}'),
    (['--export', '{tmp}/x.txt'], "unknown export format 'txt'"),
    (['--export', '{tmp}'], '{tmp}: is a directory'),
    (['--plots', '{file}'], '{file}: is not a directory'),
    (['--html', '{file}/page.html'], '{file} is not a directory'),
    (['--export', '{tmp}/x.csv', '--topics', 'no/such_topic'],
     "'no/such_topic' is not a per-step data topic"),
    (['--topics', t.BODY_STATE], '--topics selects what --export writes'),
    (['--html', '{file}'], '{file}: exists; pass --force to overwrite it'),
])
def test_bad_arguments_fail_before_any_reading(run, tmp_path, monkeypatch, capsys, args,
                                               names):
    plain = tmp_path / 'file.txt'
    plain.write_text('a file, not a directory')
    fill = {'file': plain, 'tmp': tmp_path}
    before = sorted(tmp_path.rglob('*'))

    def no_reading(*_, **__):
        raise AssertionError('the messages were read before the arguments were checked')
    monkeypatch.setattr('rths_nodes.replay.recording.read_recording', no_reading)
    code = cli.main(['inspect', str(run), *[a.format(**fill) for a in args]])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count('\n') == 1 and err.startswith('rths inspect: ')
    assert names.format(**fill) in err
    assert sorted(tmp_path.rglob('*')) == before                      # nothing written


def test_force_overwrites_an_existing_output(run, tmp_path):
    page = tmp_path / 'page.html'
    page.write_text('an older page')
    assert cli.main(['inspect', str(run), '--html', str(page), '--plot', 'wave_elevation',
                     '--force']) == 0
    assert page.read_text().startswith('<!DOCTYPE html>')


def _copy(src, dst, end_metadata=None, keep_end_event=False):
    """A recording copied message by message, as a recorder closed without an end record
    (or with `end_metadata`) would leave it."""
    contents = read_recording(src)
    metadata = {k: v for k, v in contents.metadata.items() if k != 'rths_run_end'}
    writer = RunWriter(dst, metadata)
    entries = sorted((int(o), n, int(time_ns), p) for n, d in contents.topics.items()
                     for o, time_ns, p in zip(d.order, d.log_time, d.payloads()))
    for _, topic, time_ns, payload in entries:
        if topic != t.EVENT or keep_end_event:
            writer.write(topic, time_ns, payload)
    writer.close(end_metadata)
    return dst


def test_summary_and_inspect_of_an_interrupted_run(run, tmp_path):
    assert summarize(run).end_reason == 'completed'
    assert inspect(run).end_reason == f'ended: completed at step {STEPS - 1}'
    stopped = _copy(run, tmp_path / 'stopped.mcap')
    assert summarize(stopped).end_reason == 'interrupted (no end record)'
    assert inspect(stopped).end_reason == 'interrupted (no end record)'
    # what the graph's recorder writes when a signal stops it before the run's end
    signalled = _copy(run, tmp_path / 'signalled.mcap',
                      {'rths_run_end': {'signal': 'SIGTERM', 'steps': '412'}})
    assert summarize(signalled).end_reason == 'interrupted by SIGTERM after 412 steps'
    assert 'run:                 interrupted by SIGTERM' in summarize(signalled).text()
    assert inspect(signalled).end_reason == 'interrupted by SIGTERM after 412 steps'


def test_step_account_matches_a_step_by_step_count():
    rng = np.random.default_rng(3)
    exchange = 5
    steps = {n: np.arange(200) for n in (t.STEP, t.BODY_STATE, t.FORCE_COMMAND)}
    steps[t.BODY_STATE] = np.delete(steps[t.BODY_STATE], [57, 58])
    steps[t.FORCE_COMMAND] = np.append(steps[t.FORCE_COMMAND], [90, 230])
    steps[t.FAIRLEAD_FORCE] = np.concatenate(([0], np.arange(0, 200, exchange)))
    steps[t.FAIRLEAD_STATE] = rng.permutation(np.delete(np.arange(0, 200, exchange), 7))
    account = StepAccount.from_steps(exchange, steps)

    def want(topic, k):
        if topic in (t.STEP, t.BODY_STATE, t.FORCE_COMMAND):
            return 1
        return (2 if topic == t.FAIRLEAD_FORCE and k == 0 else 1) if k % exchange == 0 else 0
    count = {n: {} for n in steps}
    for n, ks in steps.items():
        for k in ks.tolist():
            count[n][k] = count[n].get(k, 0) + 1
    last = max(max(c) for c in count.values())
    complete = [all(count[n].get(k, 0) >= want(n, k) for n in steps) for k in range(last + 1)]
    assert account.last_complete_step() == complete.index(False) - 1 == 34
    for n in steps:
        missing = [k for k in range(last + 1) if count[n].get(k, 0) < want(n, k)]
        repeated = [k for k in range(last + 1) if count[n].get(k, 0) > want(n, k)]
        assert account.gaps(n) == (missing, repeated), n
