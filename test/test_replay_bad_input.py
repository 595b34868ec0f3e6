"""Bad input: a cut or corrupt file yields its readable prefix with a warning naming the last
complete step; an unknown schema or a non-ROS 2 MCAP is a clear error; nothing is ever written
into the file being read."""
import hashlib
import io
import os

import pytest
from mcap.writer import Writer

from rths_nodes import cli
from rths_nodes import topics as t
from rths_nodes.recording.reader import RecordingError
from rths_nodes.replay.export import export
from rths_nodes.replay.recording import Recording, TruncatedRecordingWarning
from rths_nodes.replay.stats import inspect
from rths_nodes.replay.verify import verify

from conftest import STEPS  # the 600-step `run` fixture (conftest.py)


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest(), os.stat(path).st_mtime_ns


def complete_steps(path):
    """Oracle: steps that hold every per-step message, counted from the intact file."""
    rec = Recording(path)
    for _ in rec.messages():
        pass
    return rec.account


@pytest.mark.parametrize('fraction', [0.3, 0.55, 0.8, 0.999])
def test_truncated_file_yields_prefix_and_names_last_complete_step(run, tmp_path, fraction):
    data = run.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * fraction)])
    rec = Recording(cut)
    with pytest.warns(TruncatedRecordingWarning, match=r'last complete step is (\d+)') as w:
        got = list(rec.messages())
    last = rec.account.last_complete_step()
    assert f'last complete step is {last} ' in str(w[0].message)
    full = list(Recording(run).messages())
    assert [m.data for m in got] == [m.data for m in full[:len(got)]]   # a true prefix
    assert 0 < len(got) <= len(full)
    if fraction < 0.9:
        assert last < STEPS - 1
    # every step up to `last` is whole in the prefix, the next is not
    steps = {}
    for m in got:
        steps.setdefault(m.step, set()).add(m.topic)
    per_step = {t.STEP, t.BODY_STATE, t.FORCE_COMMAND, t.ACTUATOR_STATE, t.BODY_WRENCH}
    assert all(per_step <= steps[k] for k in range(last + 1))
    assert last == STEPS - 1 or not per_step <= steps.get(last + 1, set())


def test_truncated_file_verifies_its_complete_steps_and_inspect_flags_it(run, tmp_path, capsys):
    data = run.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    with pytest.warns(TruncatedRecordingWarning):
        report = verify(cut)
    assert report.ok, report.text()
    assert 0 < report.last_step < STEPS - 1 and report.truncated
    with pytest.warns(TruncatedRecordingWarning):
        summary = inspect(cut)
    assert summary.truncated and summary.last_complete_step == report.last_step
    assert not any(s.missing for s in summary.topics)   # the tail is the cut, not a gap
    with pytest.warns(TruncatedRecordingWarning):
        assert cli.main(['inspect', str(cut)]) == 1
    assert 'TRUNCATED' in capsys.readouterr().out


@pytest.mark.parametrize('fill', [b'\xff', b'\x00', b'\x5a\xa5'])
def test_partial_copy_with_garbage_tail_stops_at_the_damage(run, tmp_path, fill):
    """A copy whose second half is not the file's (preallocated or overwritten blocks)."""
    data = bytearray(run.read_bytes())
    middle = len(data) // 2
    data[middle:] = (fill * len(data))[:len(data) - middle]
    bad = tmp_path / 'corrupt.mcap'
    bad.write_bytes(bytes(data))
    with pytest.warns(TruncatedRecordingWarning, match='last complete step'):
        got = list(Recording(bad).messages())
    assert 0 < len(got) < len(list(Recording(run).messages()))


def _mcap(path, profile, schema_name, schema_encoding, message_encoding, payload=b'{}'):
    stream = io.BytesIO()
    writer = Writer(stream)
    writer.start(profile=profile, library='test')
    schema = writer.register_schema(schema_name, schema_encoding, b'int32 x\n')
    channel = writer.register_channel('data', message_encoding, schema)
    writer.add_message(channel, 0, payload, 0)
    writer.finish()
    path.write_bytes(stream.getvalue())
    return path


@pytest.mark.parametrize('profile, name, schema_enc, msg_enc, expect', [
    ('', 'Foo', 'jsonschema', 'json', "profile is '', not 'ros2'"),
    ('ros1', 'foo/Bar', 'ros1msg', 'ros1', "profile is 'ros1'"),
    ('ros2', 'foo/msg/Bar', 'jsonschema', 'cdr', "schema encoding 'jsonschema'"),
    ('ros2', 'foo/msg/Bar', 'ros2msg', 'json', "message encoding 'json'"),
])
def test_non_ros2_mcap_is_a_clear_error(tmp_path, capsys, profile, name, schema_enc, msg_enc,
                                        expect):
    path = _mcap(tmp_path / 'other.mcap', profile, name, schema_enc, msg_enc)
    with pytest.raises(RecordingError, match=expect):
        Recording(path)
    assert cli.main(['inspect', str(path)]) == 2
    assert expect in capsys.readouterr().err


def test_unknown_schema_is_a_clear_error(tmp_path, capsys):
    payload = b'\x00\x01\x00\x00' + (7).to_bytes(4, 'little')
    path = _mcap(tmp_path / 'unknown.mcap', 'ros2', 'no_such_pkg/msg/Thing', 'ros2msg', 'cdr',
                 payload)
    rec = Recording(path)                      # describable: the profile is right
    with pytest.raises(RecordingError, match=r"schema 'no_such_pkg/msg/Thing'.*not installed"):
        rec.message_type('data')
    summary = inspect(path)
    assert 'not installed' in summary.topics[0].decodable
    assert cli.main(['replay', '--verify', str(path)]) == 2
    assert 'rths_config' in capsys.readouterr().err
    assert cli.main(['replay', str(path), '--lockstep']) == 2
    assert 'unknown schema' in capsys.readouterr().err


def test_not_an_mcap_and_missing_file(tmp_path):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'this is not an mcap file at all' * 10)
    with pytest.raises(RecordingError, match='not an MCAP file'):
        Recording(junk)
    with pytest.raises(RecordingError, match='no such file'):
        Recording(tmp_path / 'absent.mcap')
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    with pytest.raises(RecordingError, match='not an MCAP file'):
        Recording(empty)


def test_nothing_is_written_into_the_file_being_read(run, tmp_path):
    before = digest(run)
    os.chmod(run, 0o444)          # and every reader works on a read-only file
    try:
        assert cli.main(['inspect', str(run), '--json']) == 0
        assert cli.main(['inspect', str(run), '--html', str(tmp_path / 'p.html'),
                         '--plot', 'force_tracking', '--export', str(tmp_path / 'x.csv')]) == 0
        assert cli.main(['replay', '--verify', str(run), '--node', 'actuator']) == 0
        with pytest.raises(ValueError, match='refusing to write into it'):
            export(run, run)
        assert cli.main(['inspect', str(run), '--export', str(run)]) == 2
    finally:
        os.chmod(run, 0o644)
    assert digest(run) == before
