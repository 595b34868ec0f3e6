"""Intra-process delivery of the composed graph: queued in publication order, never a call
nested in a publish, and handed to DDS only while someone outside the process listens."""
import signal
import subprocess
import sys
import threading
from contextlib import contextmanager

import pytest
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from graph_tools import launch, signal_group, wait_for
from rths_nodes import topics as t
from rths_nodes.cdr import decode, decode_once
from rths_nodes.nodes import intra_process
from rths_nodes import messages as msgs
from rths_nodes.nodes.common import LOOP_QOS
from rths_nodes.nodes.intra_process import IntraProcessBus
from rths_nodes.recording.cdr import stamp_and_step
from rths_nodes.recording.reader import read_messages
from rths_nodes.timing import Schedule


ALL = ('clock', 'wec_body', 'rate_transition', 'mooring', 'actuator', 'recorder')
TARGET = tuple(n for n in ALL if n != 'mooring')


class FakeDdsPublisher:
    def __init__(self, subscribers=0):
        self.subscribers = subscribers
        self.sent = []

    def publish(self, payload):
        self.sent.append(payload)

    def get_subscription_count(self):
        return self.subscribers


def test_deliveries_are_queued_in_order_and_never_nested():
    bus = IntraProcessBus(ALL)
    step = bus.publisher(t.STEP, FakeDdsPublisher())
    state = bus.publisher(t.BODY_STATE, FakeDdsPublisher())
    log = []

    def on_step(payload):
        log.append(('step', payload))
        state.publish(payload + b'!')        # runs after every delivery queued before it
        log.append(('step done', payload))

    bus.subscribe(t.STEP, on_step)
    bus.subscribe(t.BODY_STATE, lambda payload: log.append(('state 1', payload)))
    bus.subscribe(t.BODY_STATE, lambda payload: log.append(('state 2', payload)))
    step.publish(b'1')
    step.publish(b'2')
    assert log == []                         # nothing runs inside publish
    assert bus.deliver(100) == 6
    assert log == [('step', b'1'), ('step done', b'1'), ('step', b'2'), ('step done', b'2'),
                   ('state 1', b'1!'), ('state 2', b'1!'), ('state 1', b'2!'),
                   ('state 2', b'2!')]
    assert bus.deliver(100) == 0


def test_deliver_stops_at_its_limit():
    bus = IntraProcessBus(ALL)
    pub = bus.publisher(t.STEP, FakeDdsPublisher())
    got = []
    bus.subscribe(t.STEP, got.append)
    for i in range(5):
        pub.publish(bytes([i]))
    assert bus.deliver(3) == 3 and got == [b'\x00', b'\x01', b'\x02']
    assert bus.deliver(3) == 2 and len(got) == 5


def test_dds_gets_the_bytes_only_while_someone_outside_listens(monkeypatch):
    monkeypatch.setattr(intra_process, 'MIRROR_REFRESH', 0.0)
    dds = FakeDdsPublisher(subscribers=0)
    bus = IntraProcessBus(ALL)
    pub = bus.publisher(t.STEP, dds)
    bus.subscribe(t.STEP, lambda payload: None)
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


def test_with_the_host_outside_its_topics_stay_on_dds_and_the_host_is_always_fed():
    bus = IntraProcessBus(TARGET)
    assert not bus.carries(t.FAIRLEAD_FORCE)      # the host publishes it
    assert not bus.carries(t.STEP_DONE) and not bus.carries(t.EVENT)   # the host reports
    assert bus.carries(t.STEP) and bus.carries(t.BODY_WRENCH)
    dds = FakeDdsPublisher(subscribers=0)
    state = bus.publisher(t.FAIRLEAD_STATE, dds)     # the host subscribes to it
    bus.refresh_outside()
    state.publish(b'x')
    assert dds.sent == [b'x']                        # before any match is ever seen
    quiet = FakeDdsPublisher(subscribers=0)
    bus.publisher(t.BODY_WRENCH, quiet).publish(b'y')
    assert quiet.sent == []


def test_a_payload_handed_to_several_subscribers_is_decoded_once():
    """The bus hands one bytes object to each subscriber in turn: the second decode of it is
    the first's message; another payload, even with the same bytes, is decoded anew."""
    payload = msgs.step_msg(Schedule(), 7)
    first = decode_once(t.TOPICS[t.STEP].type_name, payload)
    assert decode_once(t.TOPICS[t.STEP].type_name, payload) is first and first.step == 7
    again = decode_once(t.TOPICS[t.STEP].type_name, bytes(bytearray(payload)))
    assert again is not first and again == first
    other = msgs.step_done_msg(Schedule(), 7, 'recorder')
    assert decode_once(t.TOPICS[t.STEP_DONE].type_name, other).node == 'recorder'


@contextmanager
def watching(ros_env, subscribe):
    """A node of this test process in the run's ROS domain, with the subscriptions
    subscribe(node) makes, spun on a thread of its own while the body runs."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    spinner = None
    try:
        node = rclpy.create_node('watcher', context=context)
        subscribe(node)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def spin():
            try:
                executor.spin()
            except ExternalShutdownException:
                pass
        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        yield
    finally:
        rclpy.try_shutdown(context=context)
        if spinner is not None:
            spinner.join(timeout=5)


@pytest.mark.graph
def test_a_composed_run_can_be_watched_from_outside(tmp_path, ros_env, monkeypatch):
    """A subscriber in another process (this test) receives the composed run's messages
    through DDS, the very bytes the run recorded.  The run is stopped (Ctrl-C) once 200 have
    arrived, so the test does not depend on how fast the machine is."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    got = []
    with watching(ros_env, lambda node: node.create_subscription(
            t.message_class(t.TOPICS[t.BODY_STATE].type_name), t.BODY_STATE, got.append,
            LOOP_QOS, raw=True)):
        out = tmp_path / 'watched.mcap'
        proc = launch(out, ros_env, '--duration', 600, '--composed', wait=False)
        watched = wait_for(lambda: len(got) > 200, 90)
        signal_group(proc, signal.SIGINT)
        proc.communicate(timeout=60)
        assert watched, f'only {len(got)} messages arrived outside'
    recorded = {stamp_and_step(p)[1]: p for _, _, p in read_messages(out, [t.BODY_STATE])}
    steps = [decode(t.TOPICS[t.BODY_STATE].type_name, p).step for p in got]
    # what arrived up to the last recorded step is the recording; Ctrl-C may cut the
    # recorder a few steps (its lag, 50) behind what was already sent out
    last = max(recorded)
    assert sum(step <= last for step in steps) > 100
    assert all(payload == recorded[step] for step, payload in zip(steps, got) if step <= last)
    assert max(steps) - last <= 60


@pytest.mark.graph
def test_a_subscriber_to_clock_gets_it_in_a_composed_run(tmp_path, ros_env, monkeypatch):
    """/clock goes out only while someone listens: a subscriber in another process (this
    test) gets every clock_publish_every-th step's time (5 steps, 10 ms) from the moment the
    clock sees it, and the last step's.  DDS discovery takes a second or more, so the run is
    paced in real time (10 s): in lock-step a quick host ran 60 s of lab time in 7 s, and
    beside the suite's other worker that once ended before this reader had matched the
    clock's writer (only the last step's time arrived)."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    got = []
    with watching(ros_env, lambda node: node.create_subscription(
            Clock, '/clock', got.append,
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))):
        run = launch(tmp_path / 'clocked.mcap', ros_env, '--duration', 10, '--composed',
                     '--mode', 'realtime')
        assert run.returncode == 0, run.stderr
        wait_for(lambda: got and got[-1].clock.nanosec == 998_000_000 and got[-1].clock.sec == 9,
                 10)
    steps = [(m.clock.sec * 10 ** 9 + m.clock.nanosec) // 2_000_000 for m in got]
    assert steps and steps[-1] == 4_999, steps[-3:]            # the last step of 10 s
    every_fifth = steps[:-1]
    assert every_fifth and all(step % 5 == 0 for step in every_fifth)
    # best effort may drop a few; from the first one on, nearly all of them arrived
    assert len(every_fifth) > 0.9 * (4_999 - every_fifth[0]) / 5, len(every_fifth)
    assert every_fifth[0] < 2_500, every_fifth[0]     # seen within the run's first 5 s


@pytest.mark.parametrize('nodes, message', [('clock,wec_bdy', 'unknown node wec_bdy'),
                                            ('wec_body,actuator', 'the clock must be')])
def test_composed_refuses_a_bad_node_list_naming_it(nodes, message, ros_env):
    proc = subprocess.run([sys.prefix + '/lib/rths_nodes/composed', '--nodes', nodes,
                           '--ros-args'], env=ros_env, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
