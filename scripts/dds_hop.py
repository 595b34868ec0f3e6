#!/usr/bin/env python3
"""What one hop through DDS costs on this machine: a message of the loop's QoS sent to another
process, which sends it straight back (rths_nodes' FairleadState type, rclpy EventsExecutor
on both sides and the nodes' Fast DDS profile, as the nodes spin).

    .venv/bin/python scripts/dds_hop.py [--messages 1000]

Prints the round trip's p50/p99 and the publish call's cost [us].  A lock-step step of the
six-process graph is at least four such hops in a row (clock -> body -> rate transition ->
actuator -> clock), so 4 x half a round trip bounds its real-time factor from DDS alone;
scripts/benchmark.py prints that bound beside the six-process row.  (`--echo` is the other
side, started by `measure`.)
"""
import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

PING, PONG = '/rths_hop_ping', '/rths_hop_pong'
DOMAIN = '79'                      # ROS_DOMAIN_ID of the two processes
ECHO_SECONDS = 120.0               # the echo's life at most [s]


def _node(name: str, out_topic: str, in_topic: str, on_message):
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rths_nodes import topics as t
    from rths_nodes.nodes.common import LOOP_QOS
    from rths_nodes.nodes.dds_profile import use_profile
    use_profile()                    # the nodes' Fast DDS settings
    rclpy.init()
    node = rclpy.create_node(name)
    kind = t.message_class(t.TOPICS[t.FAIRLEAD_STATE].type_name)
    pub = node.create_publisher(kind, out_topic, LOOP_QOS)
    node.create_subscription(kind, in_topic, lambda payload: on_message(pub, payload), LOOP_QOS,
                             raw=True)
    executor = EventsExecutor()
    executor.add_node(node)
    return node, pub, executor, kind


def echo() -> None:
    """Send every ping straight back, until terminated (or ECHO_SECONDS)."""
    _, _, executor, _ = _node('rths_hop_echo', PONG, PING,
                              lambda pub, payload: pub.publish(payload))
    end = time.monotonic() + ECHO_SECONDS
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)


def measure(messages: int = 1000) -> dict:
    """Round trips of `messages` pings to an echo process: {'rtt_p50', 'rtt_p99',
    'publish_p50', 'hop_p50'} [us]."""
    env = dict(os.environ, ROS_DOMAIN_ID=DOMAIN, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    isolating = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')
    saved = {k: os.environ.get(k) for k in isolating}
    os.environ.update({k: env[k] for k in isolating})      # for rclpy in this process
    other = subprocess.Popen([sys.executable, __file__, '--echo'], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    arrived = []
    try:
        node, pub, executor, kind = _node('rths_hop_ping', PING, PONG,
                                          lambda pub, payload: arrived.append(
                                              time.perf_counter()))
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() < 1 or node.count_publishers(PONG) < 1:
            if time.monotonic() > deadline:
                raise RuntimeError('the echo process never matched (DDS discovery)')
            executor.spin_once(timeout_sec=0.1)
        time.sleep(0.5)
        msg = kind()
        rtt, publish = np.empty(messages), np.empty(messages)
        for i in range(messages):
            before = len(arrived)
            sent = time.perf_counter()
            pub.publish(msg)
            publish[i] = time.perf_counter() - sent
            while len(arrived) == before:
                executor.spin_once(timeout_sec=1.0)
            rtt[i] = arrived[-1] - sent
            time.sleep(0.001)              # the graph's nodes wait between messages too
    finally:
        other.terminate()
        other.wait(timeout=30)
        import rclpy
        rclpy.try_shutdown()
        for k, v in saved.items():           # the caller's runs keep their own domain
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    rtt_us, publish_us = rtt * 1e6, publish * 1e6
    return {'rtt_p50': float(np.percentile(rtt_us, 50)),
            'rtt_p99': float(np.percentile(rtt_us, 99)),
            'publish_p50': float(np.percentile(publish_us, 50)),
            'hop_p50': float(np.percentile(rtt_us, 50)) / 2}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--messages', type=int, default=1000)
    parser.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.echo:
        echo()
        return 0
    print(summary(measure(args.messages)))
    return 0


def summary(r: dict) -> str:
    """Two lines: the hop's cost and the bound it puts on the six-process graph."""
    floor = 4 * r['hop_p50'] * 1e-3
    return (f'DDS round trip to another process: p50 {r["rtt_p50"]:.0f} us, p99 '
            f'{r["rtt_p99"]:.0f} us; publish call p50 {r["publish_p50"]:.0f} us; one hop ~'
            f'{r["hop_p50"]:.0f} us\nfour hops per lock-step step (clock -> body -> rate '
            f'transition -> actuator -> clock): >= {floor:.2f} ms, so six processes <= '
            f'{2.0 / floor:.1f}x real time from DDS alone')


if __name__ == '__main__':
    raise SystemExit(main())
