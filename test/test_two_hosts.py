"""The host/target split over a network: the target side (clock, body, rate transition,
actuator, recorder) and the host side (MoorDyn) in two network namespaces joined by a veth
pair, as on two machines.  DDS finds its peers by unicast (ROS_STATIC_PEERS) over UDP only,
so every exchange crosses the link; the recording is the engine's, byte for byte."""
import os
import subprocess

import pytest

from conftest import config_with
from graph_tools import LAUNCHER, payloads
from rths_nodes.engine import Engine

pytestmark = pytest.mark.graph


def ip(*args):
    return subprocess.run(['ip', *args], capture_output=True, text=True)


@pytest.fixture
def two_hosts():
    """{'target': (namespace, address, device), 'host': (...)}; skipped where this machine
    cannot make network namespaces (it needs CAP_NET_ADMIN and iproute2)."""
    tag = os.getpid() % 200
    sides = {'target': (f'rths_t{tag}', f'10.78.{tag}.1', f'rths_vt{tag}'),
             'host': (f'rths_h{tag}', f'10.78.{tag}.2', f'rths_vh{tag}')}
    try:
        made = ip('netns', 'add', sides['target'][0])
    except FileNotFoundError:
        pytest.skip('no iproute2 (ip) on this machine')
    if made.returncode != 0:
        pytest.skip(f'cannot make a network namespace here: {made.stderr.strip()}')
    try:
        steps = [('netns', 'add', sides['host'][0]),
                 ('link', 'add', sides['target'][2], 'type', 'veth', 'peer', 'name',
                  sides['host'][2])]
        for namespace, address, device in sides.values():
            steps += [('link', 'set', device, 'netns', namespace),
                      ('-n', namespace, 'addr', 'add', f'{address}/24', 'dev', device),
                      ('-n', namespace, 'link', 'set', device, 'up'),
                      ('-n', namespace, 'link', 'set', 'lo', 'up')]
        for step in steps:
            result = ip(*step)
            assert result.returncode == 0, f'ip {" ".join(step)}: {result.stderr}'
        yield sides
    finally:
        for namespace, _, _ in sides.values():
            ip('netns', 'del', namespace)


def sent_bytes(side):
    namespace, _, device = side
    return int(subprocess.run(['ip', 'netns', 'exec', namespace, 'cat',
                               f'/sys/class/net/{device}/statistics/tx_bytes'],
                              capture_output=True, text=True, check=True).stdout)


def test_target_and_host_on_two_networked_machines_give_the_engines_bytes(two_hosts, tmp_path,
                                                                         ros_env):
    env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
               FASTDDS_BUILTIN_TRANSPORTS='UDPv4', RTHS_SKIP_SETUP='1')
    run = ('--duration', 2, '--seed', 3)
    target, host = two_hosts['target'], two_hosts['host']
    before = sent_bytes(target), sent_bytes(host)
    host_side = subprocess.Popen(
        ['ip', 'netns', 'exec', host[0], 'bash', str(LAUNCHER), '--side', 'host',
         '--out', str(tmp_path / 'host.mcap'), *map(str, run)],
        env=dict(env, ROS_STATIC_PEERS=target[1]), stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    try:
        out = tmp_path / 'target.mcap'
        proc = subprocess.run(
            ['ip', 'netns', 'exec', target[0], 'bash', str(LAUNCHER), '--side', 'target',
             '--out', str(out), *map(str, run)],
            env=dict(env, ROS_STATIC_PEERS=host[1]), capture_output=True, text=True,
            timeout=180)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert host_side.wait(timeout=30) == 0, host_side.stdout.read()
    finally:
        host_side.kill()
    # 200 exchanges each way, and the discovery, went over the link
    to_host, to_target = sent_bytes(target) - before[0], sent_bytes(host) - before[1]
    assert to_host > 200 * 60 and to_target > 200 * 60, (to_host, to_target)
    engine = tmp_path / 'engine.mcap'
    Engine(config_with(clock={'duration': 2.0}, shared={'seed': 3}), engine, tmp_path).run()
    assert payloads(out) == payloads(engine)
