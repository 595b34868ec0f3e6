"""Intra-process delivery for the graph composed in one process.

What rclcpp's intra-process manager does for components in one container, for rclpy, which
has none: a message published on a loop topic goes straight to the subscriptions of the
nodes in this process, as the same serialized bytes, without a round trip through DDS.
Delivery is queued, never a nested call, so a node's callback never runs inside another
node's publish; the composed spin loop drains the queue in publication order.  Because every
node computes step k from the step indices its inputs carry (DESIGN §4), the bytes are those
of the six-process graph.

Which topics it carries follows from who is in the process (rths_nodes.topics names each
topic's publishers and subscribers): a topic every publisher of which is here goes through
the bus, and to DDS as well when a node of the graph outside subscribes to it; a topic that
a node outside publishes (the host's answer, when the mooring runs on its own) stays on DDS
for everyone, so nothing arrives twice.  While any other process (a `ros2 topic echo`, a
bridge to Foxglove) subscribes to a bus topic, its messages are published to DDS too, but
only the graph's own nodes can feed one.
"""
from __future__ import annotations

import time
from collections import defaultdict, deque
from itertools import repeat
from typing import Callable, Iterable

from .. import topics as t

RECORDER = 'recorder'         # subscribes to every topic
MIRROR_REFRESH = 0.5          # wall time between checks for subscribers outside [s]


class LoopPublisher:
    """A node's publisher on a loop topic: queues the bytes for the subscribers in this
    process, and hands them to DDS while anyone outside listens."""

    def __init__(self, bus: 'IntraProcessBus', topic: str, dds_publisher, graph_outside: bool):
        self._bus = bus
        self.topic = topic
        self.dds = dds_publisher
        self.graph_outside = graph_outside   # a node of the graph outside needs the topic
        self.outside = graph_outside         # publish to DDS too

    def publish(self, payload: bytes) -> None:
        self._bus.publish(self.topic, payload)
        if self.outside:
            self.dds.publish(payload)

    def get_subscription_count(self) -> int:
        """Subscribers in this process plus those outside, like rclpy's publisher."""
        return self._bus.subscriber_count(self.topic) + self.dds.get_subscription_count()

    def wait_for_all_acked(self, *timeout) -> bool:
        """Like rclpy's (optional timeout, a Duration): the bus delivers in this process."""
        return self.dds.wait_for_all_acked(*timeout) if self.outside else True


class IntraProcessBus:
    """The loop topics' subscriptions of the nodes in this process and the queue of
    deliveries not yet made."""

    def __init__(self, local_nodes: Iterable[str]):
        self.local = frozenset(local_nodes)
        self._subscriptions: dict[str, list[Callable[[bytes], None]]] = defaultdict(list)
        self._queue: deque = deque()
        self._publishers: list[LoopPublisher] = []
        self._refreshed = 0.0

    def carries(self, topic: str) -> bool:
        """True when every node that publishes the topic is in this process."""
        return set(t.TOPICS[topic].publishers) <= self.local

    def _needed_outside(self, topic: str) -> bool:
        subscribers = set(t.TOPICS[topic].subscribers) | {RECORDER}
        return not subscribers <= self.local

    def publisher(self, topic: str, dds_publisher) -> LoopPublisher:
        pub = LoopPublisher(self, topic, dds_publisher, self._needed_outside(topic))
        self._publishers.append(pub)
        return pub

    def subscribe(self, topic: str, callback: Callable[[bytes], None]) -> None:
        self._subscriptions[topic].append(callback)

    def subscriber_count(self, topic: str) -> int:
        return len(self._subscriptions.get(topic, ()))

    def publish(self, topic: str, payload: bytes) -> None:
        self._queue.extend(zip(self._subscriptions[topic], repeat(payload)))

    def deliver(self, limit: int) -> int:
        """Run up to `limit` queued callbacks, oldest first; the number run."""
        queue = self._queue
        done = 0
        while queue and done < limit:
            callback, payload = queue.popleft()
            callback(payload)
            done += 1
        return done

    def refresh_outside(self) -> None:
        """Every MIRROR_REFRESH s: which publishers have a subscriber outside this process.
        (The nodes' subscriptions to bus topics are not DDS subscriptions, so every match is
        outside.)"""
        now = time.monotonic()
        if now - self._refreshed < MIRROR_REFRESH:
            return
        self._refreshed = now
        for pub in self._publishers:
            pub.outside = pub.graph_outside or pub.dds.get_subscription_count() > 0
