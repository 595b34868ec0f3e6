"""Every command the README shows exists with the options it is shown with (the README's
first command itself runs, as written, in .ci/run)."""
import functools
import re
import shlex
import subprocess
import sys

import pytest

from graph_tools import LAUNCHER, ROOT, readme_command_lines


def readme_commands():
    """Command lines of the README's bash blocks that start with scripts/rths or the
    launcher (two-column blocks skipped)."""
    return [line for line in readme_command_lines()
            if line.startswith('scripts/rths') and line.count('scripts/') == 1]


def options_of(help_text):
    return set(re.findall(r'(--[a-z][a-z0-9-]*)', help_text))


def help_of(words):
    if words[0] == 'scripts/rths_launch.sh':
        return _help(('bash', str(LAUNCHER)))
    sub = [w for w in words[1:3] if not w.startswith('-')][:2]
    return _help((sys.executable, '-m', 'rths_nodes.cli',
                  *(sub if sub[0] == 'sysid' else sub[:1])))


@functools.lru_cache(maxsize=None)
def _help(command: tuple) -> str:
    return subprocess.run([*command, '--help'], capture_output=True, text=True, timeout=120,
                          cwd=ROOT).stdout


COMMANDS = readme_commands()


def test_the_readme_shows_commands():
    assert len(COMMANDS) >= 20
    assert COMMANDS[0].startswith('scripts/rths_launch.sh')


@pytest.mark.parametrize('line', COMMANDS)
def test_every_option_the_readme_uses_exists(line):
    words = shlex.split(line.replace('...', '').replace('…', ''))
    known = options_of(help_of(words))
    used = {w.split('=')[0] for w in words if w.startswith('--')}
    assert used <= known, f'{line}: unknown {sorted(used - known)}'
