"""The repository builds the way a ROS 2 workspace does: `colcon build` of rths_interfaces
(ament_cmake) and rths_nodes (ament_python) into an install space, which ament_index
resolves and which runs a graph with the engine's bytes.  Here the venv plays the part of
/opt/ros/jazzy (the underlay)."""
import os
import subprocess
import sys

import pytest

from conftest import ROOT, config_with
from graph_tools import NODES, payloads
from rths_nodes.engine import Engine

pytestmark = pytest.mark.graph
VENV = sys.prefix


@pytest.fixture(scope='module')
def install_space(tmp_path_factory):
    ws = tmp_path_factory.mktemp('ws')
    (ws / 'src').mkdir()
    (ws / 'src' / 'rths_nodes').symlink_to(ROOT)
    env = dict(os.environ, AMENT_PREFIX_PATH=VENV, CMAKE_PREFIX_PATH=VENV,
               PATH=f'{VENV}/bin:{os.environ["PATH"]}')
    proc = subprocess.run(
        [f'{VENV}/bin/colcon', 'build', '--base-paths', 'src/rths_nodes',
         'src/rths_nodes/msg_defs', '--cmake-args', f'-DPython3_EXECUTABLE={VENV}/bin/python',
         '-DBUILD_TESTING=OFF'], cwd=ws, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return ws / 'install'


def in_install_space(install, script, tmp_path, domain):
    """Run a bash script in a clean environment with the underlay and install/setup.bash."""
    return subprocess.run(
        ['bash', '-c', f'export AMENT_PREFIX_PATH={VENV}; source {install}/setup.bash; '
                       f'export ROS_DOMAIN_ID={domain} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; '
                       + script],
        env={'HOME': os.environ.get('HOME', '/root'), 'PATH': f'{VENV}/bin:/usr/bin:/bin'},
        cwd=tmp_path, capture_output=True, text=True, timeout=180)


def test_colcon_installs_every_executable_where_ros2_run_looks(install_space, tmp_path):
    proc = in_install_space(install_space, (
        'python -c "from ament_index_python.packages import get_package_prefix, '
        'get_package_share_directory as share; '
        "print(get_package_prefix('rths_nodes')); print(share('rths_interfaces'))\""),
        tmp_path, 1)
    assert proc.returncode == 0, proc.stderr
    prefix, interfaces = proc.stdout.split()
    assert prefix == str(install_space / 'rths_nodes')
    assert os.path.isfile(os.path.join(interfaces, 'msg', 'StepDone.msg'))
    for node in NODES + ('composed',):
        assert os.access(os.path.join(prefix, 'lib', 'rths_nodes', node), os.X_OK), node
    for name in ('default.yaml', 'actuator.yaml', 'tether.moordyn.txt',
                 'cylinder_excitation.csv'):
        assert os.path.isfile(os.path.join(prefix, 'share', 'rths_nodes', 'config', name))


def test_the_installed_package_runs_the_graph_with_the_engines_bytes(install_space, tmp_path,
                                                                     ros_env):
    out = tmp_path / 'colcon.mcap'
    proc = in_install_space(install_space, (
        f'python -m rths_nodes.cli.launch --duration 1 --seed 3 --out {out} '
        f'--logs logs && '
        f'{install_space}/rths_nodes/lib/rths_nodes/composed --ros-args '
        '--params-file logs/parameters.yaml'
        ' && python -c "import rths_nodes; print(rths_nodes.__file__)"'),
        tmp_path, ros_env['ROS_DOMAIN_ID'])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.strip().splitlines()[-1].startswith(str(install_space))
    engine = tmp_path / 'engine.mcap'
    Engine(config_with(clock={'duration': 1.0}, shared={'seed': 3}), engine, tmp_path).run()
    assert payloads(out) == payloads(engine)
