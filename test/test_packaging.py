"""`ros2 run rths_nodes <node>` resolution: executables in <prefix>/lib/rths_nodes found
through ament_index_python, each one starts and stops cleanly."""
import os
import signal
import select
import subprocess
import time
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from rths_nodes.cli.launch import main as launch_prep

NODES = ('clock', 'wec_body', 'rate_transition', 'mooring', 'actuator', 'recorder')
ROOT = Path(__file__).resolve().parent.parent


def executable(node):
    """What `ros2 run rths_nodes NODE` executes."""
    return Path(get_package_prefix('rths_nodes')) / 'lib' / 'rths_nodes' / node


def test_package_is_in_the_ament_index():
    share = Path(get_package_share_directory('rths_nodes'))
    assert (share / 'package.xml').is_file()
    assert 'rths_nodes' in (share / 'package.xml').read_text()


@pytest.mark.parametrize('node', NODES)
def test_each_executable_is_where_ros2_run_looks(node):
    path = executable(node)
    assert path.is_file() and os.access(path, os.X_OK)


def test_each_node_starts_and_stops_on_ctrl_c(tmp_path, ros_env):
    params = tmp_path / 'parameters.yaml'
    assert launch_prep(['--out', str(tmp_path / 'run.mcap'), '--logs', str(tmp_path)]) == 0
    procs = {n: subprocess.Popen([str(executable(n)), '--ros-args', '-r', f'__node:={n}',
                                  '--params-file', str(params)], env=ros_env,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
             for n in NODES if n != 'clock'}   # without the clock nothing advances
    logs = {n: '' for n in procs}

    def all_started():       # each node says so once its kernels are compiled
        for n, proc in procs.items():
            if proc.poll() is None and 'started, announcing readiness' not in logs[n]:
                ready, _, _ = select.select([proc.stdout], [], [], 0.05)
                if ready:
                    logs[n] += os.read(proc.stdout.fileno(), 65536).decode(errors='replace')
        return all('started, announcing readiness' in text for text in logs.values()) or \
            any(proc.poll() is not None for proc in procs.values())
    deadline = time.monotonic() + 120
    while not all_started() and time.monotonic() < deadline:
        pass
    for node, proc in procs.items():
        assert proc.poll() is None, f'{node} exited early:\n{logs[node]}'
    for proc in procs.values():
        proc.send_signal(signal.SIGINT)
    for node, proc in procs.items():
        assert proc.wait(timeout=20) == 0, f'{node}:\n{proc.stdout.read().decode()}'
    assert (tmp_path / 'run.mcap').is_file()     # the recorder closed its (empty) file


def test_a_node_refuses_an_unknown_parameter(tmp_path, ros_env):
    params = tmp_path / 'bad.yaml'
    params.write_text('/**:\n  ros__parameters: {}\nactuator:\n  ros__parameters:\n'
                      '    motor: {inertai: 1.0}\n')
    proc = subprocess.run([str(executable('actuator')), '--ros-args', '-r', '__node:=actuator',
                           '--params-file', str(params)], env=ros_env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    assert 'motor.inertai' in proc.stderr
