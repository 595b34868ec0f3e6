"""The host/target split over a network: the target side (clock, body, rate transition,
actuator, recorder) and the host side (MoorDyn) in two network namespaces joined by a veth
pair, as on two machines (scripts/two_hosts.py).  DDS finds its peer by unicast
(ROS_STATIC_PEERS) over UDP only, so every exchange crosses the link; the recording is the
engine's, byte for byte."""
import subprocess
import sys

import pytest

from conftest import ROOT, config_with
from graph_tools import LAUNCHER, payloads
from rths_nodes.engine import Engine

sys.path.insert(0, str(ROOT / 'scripts'))
from two_hosts import Unavailable, dds_environment, two_hosts  # noqa: E402

pytestmark = pytest.mark.graph


@pytest.fixture
def sides():
    try:
        with two_hosts() as pair:
            yield pair
    except Unavailable as exc:
        pytest.skip(str(exc))


def test_target_and_host_on_two_networked_machines_give_the_engines_bytes(sides, tmp_path,
                                                                         ros_env):
    env = dict(ros_env, RTHS_SKIP_SETUP='1')
    run = ['--duration', '2', '--seed', '3']
    target, host = sides['target'], sides['host']
    before = target.sent_bytes(), host.sent_bytes()
    host_side = subprocess.Popen(
        host.command(['bash', str(LAUNCHER), '--side', 'host',
                      '--out', str(tmp_path / 'host.mcap'), *run]),
        env=dds_environment(env, target), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)
    try:
        out = tmp_path / 'target.mcap'
        proc = subprocess.run(
            target.command(['bash', str(LAUNCHER), '--side', 'target', '--out', str(out),
                            *run]),
            env=dds_environment(env, host), capture_output=True, text=True, timeout=180)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert host_side.wait(timeout=30) == 0, host_side.stdout.read()
    finally:
        host_side.kill()
    # 200 exchanges each way, and the discovery, went over the link
    to_host, to_target = target.sent_bytes() - before[0], host.sent_bytes() - before[1]
    assert to_host > 200 * 60 and to_target > 200 * 60, (to_host, to_target)
    engine = tmp_path / 'engine.mcap'
    Engine(config_with(clock={'duration': 2.0}, shared={'seed': 3}), engine, tmp_path).run()
    assert payloads(out) == payloads(engine)
