"""The ROS side of `rths replay`: publish a recording's bytes on its topics, step by step.

Each recorded topic gets a publisher of its recorded type with its recorded QoS (the
channel's `offered_qos_profiles`, as `ros2 bag play` does) and every message goes out as the
exact bytes recorded (rclpy publishes `bytes` as a serialized message).  Messages leave in
step order, and within a step in the order they were recorded.

Lock-step: as fast as the subscribers acknowledge.  Every `ack_every` steps the replayer
waits until every matched subscription has acknowledged everything published (reliable QoS,
`wait_for_all_acked`, like `ros2 bag play --wait-for-all-acked`).  `ack_every` times the
messages per step stays below the QoS depth, so the writer never has to overwrite a sample a
subscriber has not received, however slow it is: nothing is lost in transit.  (Waiting after
every single step would cost a DDS heartbeat round trip, ~0.1 s, per step.)  A subscriber
that stops acknowledging for `ack_timeout` seconds ends the replay with an error.  What a
subscriber does with the samples once received is its own business: its reader keeps the
last `depth` of them per topic.  Paced: steps go out at `rate` times real time, and late steps
are counted.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .recording import Recording, RecordingError
from .selection import Pacing, StepRange

log = logging.getLogger(__name__)

CLOCK_TOPIC = '/clock'
# Lock-step acknowledgement window [steps]: at most 2 messages per topic per step, so 2*500
# unacknowledged samples stay inside the loop QoS depth (2000).
ACK_EVERY = 500


def qos_from_recording(profile: dict) -> QoSProfile:
    """rclpy QoS of a recorded offered_qos_profiles entry (defaults: the loop QoS)."""
    history = profile.get('history', 'keep_last')
    depth = int(profile.get('depth', 2000)) or 1
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if history == 'keep_all' else HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT
        if profile.get('reliability') == 'best_effort' else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if profile.get('durability') == 'transient_local' else DurabilityPolicy.VOLATILE)


@dataclass
class ReplayResult:
    steps: int = 0                  # steps published [-]
    messages: int = 0               # messages published [-]
    late_steps: int = 0             # paced mode: steps published a wall step or more late [-]
    max_lag: float = 0.0            # paced mode: worst lateness of a step [s]
    wall_time: float = 0.0          # [s]
    first_step: int | None = None
    last_step: int | None = None


class ReplayError(RuntimeError):
    """The replay could not go on (a subscriber stopped acknowledging, no subscribers)."""


class Republisher(Node):
    """Publishers for the chosen topics of one recording."""

    def __init__(self, rec: Recording, topics: list[str], clock: bool = False,
                 name: str = 'rths_replay', **kwargs):
        super().__init__(name, **kwargs)
        self.rec = rec
        self.pubs = {}
        for topic in topics:
            cls = rec.message_type(topic)
            self.pubs[topic] = self.create_publisher(
                cls, topic, qos_from_recording(rec.channel(topic).qos()))
        self.clock_pub = None
        if clock:
            from rosgraph_msgs.msg import Clock
            self._clock_cls = Clock
            self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, 10)

    def wait_for_subscribers(self, count: int, timeout: float) -> None:
        """Block until every topic's publisher has `count` matched subscriptions."""
        deadline = time.monotonic() + timeout
        while True:
            short = {n: p.get_subscription_count() for n, p in self.pubs.items()
                     if p.get_subscription_count() < count}
            if not short:
                return
            if time.monotonic() > deadline:
                raise ReplayError(
                    f'after {timeout:g} s, fewer than {count} subscriber(s) on '
                    + ', '.join(f'{n} ({c})' for n, c in sorted(short.items())))
            time.sleep(0.02)

    def publish_clock(self, time_ns: int) -> None:
        if self.clock_pub is not None:
            msg = self._clock_cls()
            msg.clock.sec, msg.clock.nanosec = divmod(time_ns, 1_000_000_000)
            self.clock_pub.publish(msg)

    def wait_acked(self, topics, timeout: float) -> None:
        for topic in topics:
            if not self.pubs[topic].wait_for_all_acked(Duration(seconds=timeout)):
                raise ReplayError(f'{topic}: a subscriber did not acknowledge within '
                                  f'{timeout:g} s; stopping rather than lose a message')

    def replay(self, selection: StepRange, pacing: Pacing, ack_timeout: float = 10.0,
               ack_every: int = ACK_EVERY) -> ReplayResult:
        result = ReplayResult()
        start = None
        period = pacing.dt_con_ns / 1e9 / pacing.rate if pacing.rate else 0.0   # [s, wall]
        for k, messages in self.rec.steps(list(self.pubs)):
            if selection.past(k):
                break
            if k not in selection:
                continue
            if start is None:       # the clock starts at the first step sent
                start = time.monotonic() - (pacing.due(k) or 0.0)
            due = pacing.due(k)
            if due is not None:
                delay = start + due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                else:
                    result.max_lag = max(result.max_lag, -delay)
                    result.late_steps += -delay >= period
            self.publish_clock(messages[0].log_time)
            for m in messages:
                self.pubs[m.topic].publish(m.data)
            if pacing.rate is None and (result.steps + 1) % ack_every == 0:
                self.wait_acked(list(self.pubs), ack_timeout)
            result.messages += len(messages)
            result.steps += 1
            result.first_step = k if result.first_step is None else result.first_step
            result.last_step = k
        if pacing.rate is None:
            self.wait_acked(list(self.pubs), ack_timeout)
        else:                             # let the tail reach reliable subscribers
            try:
                self.wait_acked(list(self.pubs), min(ack_timeout, 2.0))
            except ReplayError as exc:
                log.warning('%s', exc)
        result.wall_time = time.monotonic() - start if start is not None else 0.0
        return result


__all__ = ['Republisher', 'ReplayError', 'ReplayResult', 'RecordingError', 'qos_from_recording']
