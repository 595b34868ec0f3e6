"""The README's example commands, run as written, in order, from a scratch copy of the
repository root (its folders linked, `runs/` empty), and the files each one says it writes
are there.

Left out, each run elsewhere: the two-column two-machine block (test_two_hosts.py) and the
colcon build (test_colcon_build.py), and the test command itself (.ci/run runs it, after the
first command on an empty numba cache).  The README's placeholders get real files: `RUN.mcap`
a 2 s engine recording made here, `my_actuator.yaml` and `other_gains.yaml` small parameter files,
`runs/rths_<date>_<time>.mcap` the recording the first command wrote.  Every graph run of the
launcher (the main job first) runs for LAUNCH_SECONDS of lab time instead of the 10 or 60 s
written (`.ci/run` runs the main job for 10 s on its own, beside a CPU hog), and the fidelity
study's runs for 5 s instead of 20: six node processes step in lock-step at 0.3-0.9x real
time on two cores, so more of the same loop costs minutes of the suite and tests nothing
else.  Synopsis lines
(`DATA...`, `[--validate FILE...]`) are skipped.  The one command the README shows finding a
difference (`--verify … --config other_gains.yaml`) must exit 1 and name it, and the example
study must exit 1 naming the point that trips the winch's torque limit."""
import re
import shlex
import subprocess
import time

import pytest
from graph_tools import ROOT, isolated_process, listening, readme_command_lines

from rths_nodes import topics as t

LINKED = ('scripts', 'config', 'data', 'docs', 'rths_nodes', 'msg_defs', '.venv')
MY_ACTUATOR = """actuator:
  ros__parameters:
    controller:
      feedback_gain: 8.0
      velocity_lead: 0.010
"""
OTHER_GAINS = """actuator:
  ros__parameters:
    controller:
      feedback_gain: 4.0
"""
# README commands that end non-zero by design, with what they must say: verify finding the
# difference another configuration makes; the example study recording the point of its
# grid that trips the winch's torque limit
EXIT_STATUS = {'other_gains.yaml': (1, 'differ'), 'sea_states.yaml': (1, 'torque command')}
OUTPUT_OPTIONS = ('--out', '--plots', '--html', '--export')


def example_lines():
    """The README's commands in order: lines that start with scripts/ or .venv/, without
    two-column blocks, synopses and the test command."""
    return [line for line in readme_command_lines()
            if line.count('scripts/') == 1 and line.startswith(('scripts/', '.venv/'))
            and 'DATA...' not in line and '[--' not in line and line != 'scripts/run_tests.sh']


@pytest.fixture(scope='module')
def scratch(tmp_path_factory, ros_domain):
    root = tmp_path_factory.mktemp('readme')
    for name in LINKED:
        (root / name).symlink_to(ROOT / name)
    (root / 'runs').mkdir()
    (root / 'my_actuator.yaml').write_text(MY_ACTUATOR)
    (root / 'other_gains.yaml').write_text(OTHER_GAINS)
    made = subprocess.run(['scripts/rths', 'run', '--duration', '2', '--out', 'RUN.mcap'],
                          cwd=root, env=ros_domain, capture_output=True, text=True, timeout=300)
    assert made.returncode == 0, made.stderr
    return root


@pytest.fixture(scope='module')
def ros_domain():
    with isolated_process(2) as env:                   # the listener is in this process
        yield env


def outputs_of(words):
    """The paths a command line says it writes (every value of an output option)."""
    paths, option = [], None
    for word in words:
        if option:
            paths.append(word)
            option = None
        elif word in OUTPUT_OPTIONS:
            option = word
    return paths


def newest_launch_recording(root):
    found = sorted((root / 'runs').glob('rths_*.mcap'))
    assert found, 'the first command left no runs/rths_<date>_<time>.mcap'
    return found[-1].relative_to(root).as_posix()


def shortened(line):
    """The line as the suite runs it: less lab time, the same code (module docstring)."""
    if line.startswith(LAUNCHER):
        return re.sub(r'--duration \d+', f'--duration {LAUNCH_SECONDS}', line)
    return SHORTENED.get(line, line)


def run_line(line, root, env):
    line = shortened(line)
    if '<date>_<time>' in line:
        line = re.sub(r'runs/rths_<date>_<time>\.mcap', newest_launch_recording(root), line)
    start = time.monotonic()
    command = dict(args=['bash', '-c', line], cwd=root, env=env, capture_output=True,
                   text=True, timeout=900)
    if '--wait-for-subscribers' in line:
        with listening(list(t.TOPICS)) as got:      # --wait-for: one on every topic
            done = subprocess.run(**command)
        assert got[t.STEP], f'{line}: the listener heard nothing'
    else:
        done = subprocess.run(**command)
    wall = time.monotonic() - start
    return done, wall


LINES = example_lines()
MAIN_JOB = 'scripts/rths_launch.sh --duration 60'
FIDELITY_STUDY = '.venv/bin/python scripts/fidelity_study.py'
# commands run for less lab time than written: the same code, a shorter loop
LAUNCHER, LAUNCH_SECONDS = 'scripts/rths_launch.sh', 2
SHORTENED = {FIDELITY_STUDY: FIDELITY_STUDY + ' --duration 5'}


def test_the_readme_has_its_examples():
    assert len(LINES) >= 25
    assert LINES[0] == MAIN_JOB
    assert shortened(MAIN_JOB) == 'scripts/rths_launch.sh --duration 2'
    launched = [shortened(line) for line in LINES if line.startswith(LAUNCHER)]
    assert len(launched) >= 7 and all('--duration 2 ' in f'{line} ' for line in launched)


@pytest.mark.parametrize('line', LINES)
def test_readme_example_runs_as_written(line, scratch, ros_domain):
    done, wall = run_line(line, scratch, ros_domain)
    want, says = next((v for key, v in EXIT_STATUS.items() if key in line), (0, ''))
    said = (done.stdout + done.stderr)[-3000:]
    assert done.returncode == want, f'{line}\n(exit {done.returncode}, {wall:.0f} s)\n{said}'
    assert says in said, said
    words = shlex.split(line)
    for path in outputs_of(words):
        written = scratch / path
        assert written.exists(), f'{line}: no {path}'
        if written.is_dir():
            assert any(written.iterdir()), f'{line}: {path} is empty'
    assert 'Traceback' not in said, said
    print(f'{wall:5.1f} s  {line}')
