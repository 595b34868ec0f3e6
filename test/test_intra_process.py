"""Intra-process delivery of the composed graph: queued in publication order, never a call
nested in a publish, and handed to DDS only while someone outside the process listens."""
import threading

import pytest
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from graph_tools import launch
from rths_nodes import topics as t
from rths_nodes.cdr import decode
from rths_nodes.nodes import intra_process
from rths_nodes.nodes.common import LOOP_QOS
from rths_nodes.nodes.intra_process import IntraProcessBus
from rths_nodes.recording.cdr import stamp_and_step
from rths_nodes.recording.reader import read_messages


class FakeDdsPublisher:
    def __init__(self, subscribers=0):
        self.subscribers = subscribers
        self.sent = []

    def publish(self, payload):
        self.sent.append(payload)

    def get_subscription_count(self):
        return self.subscribers


def test_deliveries_are_queued_in_order_and_never_nested():
    bus = IntraProcessBus()
    a = bus.publisher('a', FakeDdsPublisher())
    b = bus.publisher('b', FakeDdsPublisher())
    log = []

    def on_a(payload):
        log.append(('a', payload))
        b.publish(payload + b'!')            # runs after every delivery queued before it
        log.append(('a done', payload))

    bus.subscribe('a', on_a)
    bus.subscribe('b', lambda payload: log.append(('b', payload)))
    bus.subscribe('b', lambda payload: log.append(('b2', payload)))
    a.publish(b'1')
    a.publish(b'2')
    assert log == []                         # nothing runs inside publish
    assert bus.deliver(100) == 6
    assert log == [('a', b'1'), ('a done', b'1'), ('a', b'2'), ('a done', b'2'),
                   ('b', b'1!'), ('b2', b'1!'), ('b', b'2!'), ('b2', b'2!')]
    assert bus.deliver(100) == 0


def test_deliver_stops_at_its_limit():
    bus = IntraProcessBus()
    pub = bus.publisher('a', FakeDdsPublisher())
    got = []
    bus.subscribe('a', got.append)
    for i in range(5):
        pub.publish(bytes([i]))
    assert bus.deliver(3) == 3 and got == [b'\x00', b'\x01', b'\x02']
    assert bus.deliver(3) == 2 and len(got) == 5


def test_dds_gets_the_bytes_only_while_someone_outside_listens(monkeypatch):
    monkeypatch.setattr(intra_process, 'MIRROR_REFRESH', 0.0)
    dds = FakeDdsPublisher(subscribers=0)
    bus = IntraProcessBus()
    pub = bus.publisher('a', dds)
    bus.subscribe('a', lambda payload: None)
    assert pub.get_subscription_count() == 1
    pub.publish(b'x')
    bus.refresh_outside()
    assert dds.sent == []
    dds.subscribers = 1
    bus.refresh_outside()
    pub.publish(b'y')
    assert dds.sent == [b'y'] and pub.get_subscription_count() == 2
    dds.subscribers = 0
    bus.refresh_outside()
    pub.publish(b'z')
    assert dds.sent == [b'y']


@pytest.mark.graph
def test_a_composed_run_can_be_watched_from_outside(tmp_path, ros_env, monkeypatch):
    """A subscriber in another process (this test) receives the composed run's messages
    through DDS, the very bytes the run recorded."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    got = []
    spinner = None
    try:
        node = rclpy.create_node('watcher', context=context)
        node.create_subscription(t.message_class(t.TOPICS[t.BODY_STATE].type_name),
                                 t.BODY_STATE, got.append, LOOP_QOS, raw=True)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def spin():
            try:
                executor.spin()
            except ExternalShutdownException:
                pass
        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        out = tmp_path / 'watched.mcap'
        proc = launch(out, ros_env, '--duration', 30, '--composed')
        assert proc.returncode == 0, proc.stdout + proc.stderr
    finally:
        rclpy.try_shutdown(context=context)
        if spinner is not None:
            spinner.join(timeout=5)
    recorded = {stamp_and_step(p)[1]: p for _, _, p in read_messages(out, [t.BODY_STATE])}
    assert len(got) > 100
    for payload in got:
        step = decode(t.TOPICS[t.BODY_STATE].type_name, payload).step
        assert payload == recorded[step]
