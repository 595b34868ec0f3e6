"""Two "machines" on one: network namespaces joined by a veth pair, for running the target
and the host side of a run over a real network stack (UDP through the kernel, no shared
memory).  Needs root (CAP_NET_ADMIN) and iproute2; used by test/test_two_hosts.py and
scripts/benchmark.py.

    with two_hosts() as sides:            # {'target': Side, 'host': Side}
        sides['host'].run([...])          # a command inside the host's namespace
"""
from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
from dataclasses import dataclass


class Unavailable(RuntimeError):
    """This machine cannot make network namespaces (no iproute2, or not permitted)."""


@dataclass(frozen=True)
class Side:
    namespace: str
    address: str            # IPv4 on the veth link
    device: str             # its end of the veth pair

    def command(self, argv: list[str]) -> list[str]:
        """argv, run inside this side's namespace."""
        return ['ip', 'netns', 'exec', self.namespace, *argv]

    def sent_bytes(self) -> int:
        """Bytes this side has sent over the link so far."""
        return int(subprocess.run(self.command(
            ['cat', f'/sys/class/net/{self.device}/statistics/tx_bytes']),
            capture_output=True, text=True, check=True).stdout)


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True)


@contextlib.contextmanager
def two_hosts(tag: int | None = None):
    """Make the pair (10.78.<tag>.1 target, .2 host), yield it, take it down again."""
    if shutil.which('ip') is None:
        raise Unavailable('no iproute2 (ip) on this machine')
    tag = os.getpid() % 200 if tag is None else tag
    sides = {'target': Side(f'rths_t{tag}', f'10.78.{tag}.1', f'rths_vt{tag}'),
             'host': Side(f'rths_h{tag}', f'10.78.{tag}.2', f'rths_vh{tag}')}
    made = _ip('netns', 'add', sides['target'].namespace)
    if made.returncode != 0:
        raise Unavailable(f'cannot make a network namespace here: {made.stderr.strip()}')
    try:
        steps = [('netns', 'add', sides['host'].namespace),
                 ('link', 'add', sides['target'].device, 'type', 'veth', 'peer', 'name',
                  sides['host'].device)]
        for side in sides.values():
            steps += [('link', 'set', side.device, 'netns', side.namespace),
                      ('-n', side.namespace, 'addr', 'add', f'{side.address}/24', 'dev',
                       side.device),
                      ('-n', side.namespace, 'link', 'set', side.device, 'up'),
                      ('-n', side.namespace, 'link', 'set', 'lo', 'up')]
        for step in steps:
            result = _ip(*step)
            if result.returncode != 0:
                raise RuntimeError(f'ip {" ".join(step)}: {result.stderr.strip()}')
        yield sides
    finally:
        for side in sides.values():
            _ip('netns', 'del', side.namespace)


def dds_environment(env: dict, peer: Side) -> dict:
    """DDS settings for one side: discovery beyond localhost, the other side as a unicast
    peer, UDP only (shared memory would bypass the link between namespaces)."""
    return dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', ROS_STATIC_PEERS=peer.address,
                FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
