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
