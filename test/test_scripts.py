"""The scripts a new user runs: scripts/run_tests.sh passes its arguments to pytest (a file
runs only that file), and scripts/rths works from any directory."""
import os
import subprocess

from graph_tools import ROOT


def test_run_tests_with_a_file_runs_only_that_file():
    env = dict(os.environ, RTHS_SKIP_SETUP='1')
    proc = subprocess.run(['bash', str(ROOT / 'scripts' / 'run_tests.sh'),
                           'test/test_run_cli.py::test_rths_without_a_command_shows_help'],
                          capture_output=True, text=True,
                          env=env, timeout=300, cwd='/')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert '1 passed' in proc.stdout, proc.stdout


def test_scripts_rths_runs_from_another_directory(tmp_path):
    proc = subprocess.run([str(ROOT / 'scripts' / 'rths'), '--help'], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0 and 'rths' in proc.stdout
