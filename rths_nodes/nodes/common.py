"""What every rths node shares: parameters validated against the project's schema, the loop
QoS, step_done / event publishing, the readiness handshake and the Jazzy main() idiom.

Readiness: before the clock releases step 0, each participant compiles its numba kernels
(rths_nodes.kernels: start-up, not step 0, pays for an empty cache) and then repeats a
StepDone with step = READY until its publishers have matched every subscriber the graph
expects (rths_nodes.topics), so no message of step 0 can be published into the void.
"""
from __future__ import annotations

import ctypes
import faulthandler
import signal
import sys

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from .. import cdr
from .. import messages as msgs
from ..kernels import warm_up
from .. import topics as t
from ..config import (CONFIG_DIR, GLOBAL, SCHEMA, ConfigError, RunConfig, check_node_files,
                      read_parameter_file, validate_section)
from ..recording.cdr import stamp_and_step
from .dds_profile import use_profile
from .intra_process import IntraProcessBus

READY = 2 ** 64 - 1          # StepDone.step of the readiness handshake
# How long a node that has ended its run waits for the subscribers of its events (the
# recorder) to acknowledge them before its process goes [s]; the recorder closes 0.5 s after
# the end event, so nothing later than that is recorded anyway.
END_ACK_TIMEOUT_S = 2.0

LOOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=t.QOS_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _die_with_parent() -> None:
    """Ask Linux to send SIGTERM when the launcher that started us dies (even by SIGKILL)."""
    try:
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        libc.prctl(1, signal.SIGTERM)       # PR_SET_PDEATHSIG
    except OSError:
        pass


class RthsNode(Node):
    """Base of the six nodes; subclasses create their cores, subscriptions and publishers."""

    def __init__(self, name: str, bus: IntraProcessBus | None = None):
        """`bus`: deliver the loop topics that it carries within this process (the composed
        graph) instead of through DDS."""
        super().__init__(name, automatically_declare_parameters_from_overrides=True,
                         allow_undeclared_parameters=True)
        self.role = name                     # the node it is, whatever it is remapped to
        self.bus = bus
        self.node_name = self.get_name()     # (remapped or not) once: get_name asks rcl
        self.config = self._validated_config(name)
        self.params = self.config.node(name)
        self.schedule = self.config.schedule()
        self.participants = self.config.sections[GLOBAL]['participants']
        self.finished = False
        self.ready = False
        self.process_nodes = 1               # nodes spun by this process (composed: more)
        self._publishers_by_topic = {}
        self._rejected = False               # a fault for a rejected message is sent once
        self.step_done_pub = self._loop_publisher(t.STEP_DONE)
        self.event_pub = self._loop_publisher(t.EVENT)
        self.subscribe(t.EVENT, self._on_event)
        self._ready_timer = None

    # -- configuration --------------------------------------------------------------------
    def _validated_config(self, name: str) -> RunConfig:
        """config/default.yaml, overridden by this node's ROS parameters, validated."""
        flat = {key: p.value for key, p in self._parameters.items()}
        shared = {k: v for k, v in flat.items() if k in SCHEMA[GLOBAL]}
        own = {k: v for k, v in flat.items() if k not in shared}
        where = f'parameters of node {self.get_name()}'
        validate_section(GLOBAL, shared, where, partial=True)
        validate_section(name, own, where, partial=True)
        defaults = read_parameter_file(CONFIG_DIR / 'default.yaml')
        sections = {GLOBAL: validate_section(GLOBAL, {**defaults[GLOBAL], **shared}, where),
                    name: validate_section(name, {**defaults[name], **own}, where)}
        config = RunConfig(sections, [])
        check_node_files(config, name, where)
        return config

    # -- publishing -----------------------------------------------------------------------
    def _loop_publisher(self, topic: str):
        pub = self.create_publisher(t.message_class(t.TOPICS[topic].type_name), topic, LOOP_QOS)
        return self.bus.publisher(topic, pub) if self._on_bus(topic) else pub

    def _on_bus(self, topic: str) -> bool:
        return self.bus is not None and self.bus.carries(topic)

    def publisher(self, topic: str):
        """A publisher of serialized messages on a loop topic, counted by the readiness
        handshake."""
        pub = self._loop_publisher(topic)
        self._publishers_by_topic[topic] = pub
        return pub

    def subscribe(self, topic: str, callback, raw: bool = False):
        """Subscribe with the loop QoS.  The callback gets the raw bytes (raw=True) or the
        message decoded by rths_nodes.cdr (attribute access, arrays as tuples):
        several times cheaper than rclpy's Python message objects."""
        type_name = t.TOPICS[topic].type_name

        def handler(payload):
            try:
                callback(payload if raw else cdr.decode_once(type_name, payload))
            except ValueError as exc:
                self.reject(topic, payload, exc)
        if self._on_bus(topic):
            self.bus.subscribe(topic, handler)
            return None
        return self.create_subscription(t.message_class(type_name), topic, handler, LOOP_QOS,
                                        raw=True)

    def reject(self, topic: str, payload: bytes, exc: ValueError) -> None:
        """A message this node cannot use (malformed, or not the step it expects) ends the
        run with a fault naming the topic and the problem, instead of killing the node:
        the clock then ends the run and the recorder closes its file."""
        if self._rejected:
            return
        self._rejected = True
        try:
            step = stamp_and_step(payload)[1]
        except ValueError:
            step = 0
        self.event(step if step < READY else 0, 'fault',
                   f'rejected a message on {topic} ({len(payload)} bytes): {exc}')

    def step_done(self, step: int) -> None:
        self.step_done_pub.publish(msgs.step_done_msg(self.schedule, step, self.node_name))

    def event(self, step: int, kind: str, reason: str) -> None:
        if kind in ('fault', 'safe_stop'):
            self.get_logger().error(f'{kind} at step {step}: {reason}')
        self.event_pub.publish(msgs.event_msg(self.schedule, step, self.node_name, kind, reason))

    # -- readiness handshake --------------------------------------------------------------
    def expected_subscribers(self, topic: str) -> int:
        listeners = [n for n in t.TOPICS[topic].subscribers if n in self.participants
                     or n == 'clock']
        return len(listeners) + (1 if 'recorder' in self.participants
                                 and self.get_name() != 'recorder' else 0)

    def start_ready_handshake(self) -> None:
        seconds = warm_up(self.config, self.role)
        self.get_logger().info(
            'started, announcing readiness' + (f' (compiled its kernels in {seconds:.1f} s: '
                                               'an empty numba cache; later runs load them)'
                                               if seconds > 1.0 else ''))
        self._ready_timer = self.create_timer(0.1, self._announce_ready)

    def publishers_matched(self) -> bool:
        return all(pub.get_subscription_count() >= self.expected_subscribers(topic)
                   for topic, pub in self._publishers_by_topic.items()) and \
            self.step_done_pub.get_subscription_count() >= 1

    def _announce_ready(self) -> None:
        if self.ready:
            self._ready_timer.cancel()
            return
        if self.publishers_matched():
            self.step_done(READY)

    def mark_started(self) -> None:
        """Called on every input: the first one stops the readiness handshake."""
        if not self.ready:
            self.ready = True
            if self._ready_timer is not None:
                self._ready_timer.cancel()

    # -- run end --------------------------------------------------------------------------
    def _on_event(self, msg) -> None:
        if msg.kind == 'end':
            self.on_end(msg)

    def on_end(self, msg) -> None:
        self.finish()

    def finish(self) -> None:
        """Done with the run, once the events published on the way (the end-of-run
        'timing' reports) are acknowledged by their subscribers: a process that leaves
        straight after publishing takes samples still in flight with it, and a six-process
        run on a busy machine lost the rate transition's timing event that way."""
        self.event_pub.wait_for_all_acked(Duration(seconds=END_ACK_TIMEOUT_S))
        self.finished = True

    def close(self) -> None:
        """Release what the core holds (files, MoorDyn); called once on the way out."""


STOPPED_BY: list[str] = []   # the signal that stopped this process ('SIGINT', 'SIGTERM')
# Once stopped by a signal, a node that has not left within this many seconds prints where
# each of its threads is (faulthandler) and exits with status 1: Ctrl-C never leaves a node
# hanging, and the traceback says what held it.  Closing the longest recording takes < 2 s.
SHUTDOWN_GRACE_S = 15.0


def start_process(args) -> None:
    """Initialise rclpy for a node process that ends cleanly on Ctrl-C, on SIGTERM and when
    its launcher dies, with the project's Fast DDS profile (dds_profile).  rclpy's own signal
    handlers stay out: they would shut the context down under the loop, so that the next
    publish of a callback still running raises."""
    _die_with_parent()
    use_profile()
    signal.signal(signal.SIGINT, _stop_like_ctrl_c)
    signal.signal(signal.SIGTERM, _stop_like_ctrl_c)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)


def _stop_like_ctrl_c(signum, frame):
    """SIGINT (Ctrl-C) and SIGTERM (the launcher's, or the parent-death signal) ask a node
    to stop; which one it was is kept in STOPPED_BY (the recorder records it).  The request
    is a flag that the spin loop reads between two turns of the executor, never an exception
    raised wherever the signal lands: raised inside a callback it would cut the recorder's
    MCAP writer between writing bytes and counting them, and the file closed afterwards
    would point its summary at the wrong offset.  Before the loop spins (a node still
    compiling its kernels) the signal interrupts at once: nothing is being recorded yet.
    A second signal (Ctrl-C in a terminal reaches the node and the launcher, which passes it
    on) changes nothing."""
    STOPPED_BY.append(signal.Signals(signum).name)
    if len(STOPPED_BY) == 1:
        faulthandler.dump_traceback_later(SHUTDOWN_GRACE_S, exit=True)
        if not _spinning:
            raise KeyboardInterrupt


_spinning = False      # the spin loop has begun: a stop signal is a request, not an exception


def running(nodes) -> bool:
    """The spin loop's condition: rclpy up, no stop requested, some node not finished.
    From its first call on, stop signals are read here rather than raised."""
    global _spinning
    _spinning = True
    return rclpy.ok() and not STOPPED_BY and not all(node.finished for node in nodes)


def leave(executor, nodes) -> None:
    """The way out of a node process: stop the executor before the nodes it holds go (its
    own threads must not outlive them into interpreter shutdown), close each node's core,
    destroy the nodes, shut rclpy down."""
    if executor is not None:
        executor.shutdown(timeout_sec=SHUTDOWN_GRACE_S / 3)
    for node in nodes:
        node.close()
        node.destroy_node()
    rclpy.try_shutdown()


def spin_node(node_class, args=None) -> int:
    """Jazzy idiom: init, spin (EventsExecutor with a timeout) until the run ends, shut down."""
    start_process(args)
    node = executor = None
    code = 0
    try:
        try:
            node = node_class()
        except ConfigError as exc:
            print(f'configuration error: {exc}', file=sys.stderr)
            return 2
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        executor.add_node(node)
        poll = getattr(node, 'poll', None)
        while running([node]):
            executor.spin_once(timeout_sec=getattr(node, 'spin_timeout', 0.1))
            if poll is not None:
                poll()
        code = getattr(node, 'exit_code', 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        leave(executor, [] if node is None else [node])
    return code
