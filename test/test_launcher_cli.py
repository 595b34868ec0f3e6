"""The launcher's command line: every mistake is refused before anything starts, naming it."""
import subprocess

import pytest

from graph_tools import LAUNCHER


def launcher(*args):
    return subprocess.run(['bash', str(LAUNCHER), *args], capture_output=True, text=True,
                          timeout=30, env={'RTHS_SKIP_SETUP': '1', 'PATH': '/usr/bin:/bin'})


@pytest.mark.parametrize('args, message', [
    (('--frobnicate',), "unknown argument '--frobnicate'"),
    (('--out',), '--out needs a value'),
    (('--duration',), '--duration needs a value'),
    (('--side', 'middle'), "--side takes target or host, not 'middle'"),
    (('--side',), '--side needs a value'),
    (('--dds',), '--dds applies to --composed only'),
    (('--host-target', '--dds'), '--dds applies to --composed only'),
    (('--rt-priority', '0'), "--rt-priority takes a priority from 1 to 99, not '0'"),
    (('--rt-priority', 'high'), "--rt-priority takes a priority from 1 to 99, not 'high'"),
])
def test_a_bad_command_line_is_refused_naming_the_mistake(args, message):
    proc = launcher(*args)
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr


def test_help_shows_every_layout():
    proc = launcher('--help')
    assert proc.returncode == 0
    for option in ('--duration', '--config', '--out', '--seed', '--mode', '--composed',
                   '--dds', '--host-target', '--side', '--rt-priority'):
        assert option in proc.stdout, option
    assert 'set -uo' not in proc.stdout


def test_a_bad_duration_is_one_line_naming_it():
    proc = launcher('--duration', 'abc')
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == \
        ["rths_launch: argument --duration: invalid float value: 'abc' (see --help)"]


@pytest.mark.parametrize('make, message', [
    (lambda d: (d / 'run.mcap').write_bytes(b'old'), 'exists; pass --force to overwrite it'),
    (lambda d: (d / 'run.mcap').mkdir(), 'is a folder; give a file name'),
], ids=['existing-file', 'a-folder'])
def test_an_unusable_out_is_refused_and_nothing_is_written(tmp_path, make, message):
    make(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    proc = launcher('--out', str(tmp_path / 'run.mcap'))
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == before     # no empty *_logs folder
    if (tmp_path / 'run.mcap').is_file():
        assert (tmp_path / 'run.mcap').read_bytes() == b'old'


def test_an_out_below_a_file_is_refused(tmp_path):
    (tmp_path / 'plain').write_text('')
    proc = launcher('--out', str(tmp_path / 'plain' / 'run.mcap'))
    assert proc.returncode == 2 and 'is a file, not a folder' in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['plain']


def test_a_negative_duration_names_the_option_not_a_file(tmp_path):
    proc = launcher('--duration', '-5', '--out', str(tmp_path / 'r.mcap'))
    assert proc.returncode == 2
    assert '--duration must be > 0 s, got -5' in proc.stderr and 'yaml' not in proc.stderr
    assert list(tmp_path.iterdir()) == []
