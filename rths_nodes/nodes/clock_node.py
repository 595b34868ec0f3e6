"""`clock` node: the lock-step barrier, /clock for use_sim_time consumers, real-time pacing.

Releases step 0 once every participant has announced it is ready, then step k+1 as soon as
every participant has reported step k (rths_nodes.clock.LockstepBarrier; a report is the
node's last output of the step, the recorder's a StepDone: rths_nodes.clock.REPORTS).  In
real-time mode it never releases step k before its slot of Δt_con wall time (counted from the
end of step 0, which carries the start-up) and records an overrun event for every step that
finished after its slot; pacing then continues from that moment.  A participant that stays silent
for `step_timeout` ends the run with a fault naming it and the step; so does a fault or safe
stop any node reports.  Every `progress_every` s of wall time it logs the progress.  /clock
(best effort, never the barrier: DESIGN §4) carries every `clock_publish_every`-th step's
time while anyone subscribes to it (asked of DDS every CLOCK_LISTENERS_REFRESH s of wall
time), and the last step's time always: a DDS publish costs ~20-30 us in the one-process
graph even with no subscriber (measured there; ~2 us in a process of its own).

A node whose process ends is named at once, alone: the launcher, which sees the process end
and how, appends "NODE HOW" to the file named by RTHS_NODE_EXITS and sends the clock SIGUSR1;
the clock then ends the run with a fault "NODE's process ended (HOW)" instead of waiting for
the step timeout, which would also name every node that was waiting for the dead one.
"""
import math
import os
import signal
import time

import numpy as np

from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock      # the type of /clock; published as bytes

from .. import messages as msgs
from .. import topics as t
from ..clock import REPORTS, LockstepBarrier, reported_step
from .common import READY, RthsNode, spin_node

EXIT_COMPLETED, EXIT_FAULT, EXIT_SAFE_STOP = 0, 1, 3
NODE_EXITS = 'RTHS_NODE_EXITS'      # file of "NODE HOW" lines the launcher writes
CLOCK_LISTENERS_REFRESH = 0.5       # wall time between asking whether /clock has subscribers [s]


class ClockNode(RthsNode):
    def __init__(self, bus=None):
        super().__init__('clock', bus)
        total = self.schedule.steps_for(self.params['duration'])
        self.realtime = self.params['mode'] == 'realtime'
        self.barrier = LockstepBarrier(
            self.participants, self.schedule, total, self.params['recorder_lag_steps'],
            self.schedule.exchange_every - 1 if self.realtime else None)
        self.step_pub = self.publisher(t.STEP)
        self.clock_pub = self.create_publisher(
            Clock, '/clock', QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.clock_listened = False              # /clock had a subscriber when last asked
        self.clock_asked = -math.inf             # wall time of asking [s]
        self.ready_nodes: set[str] = set()
        self.started = False
        self.created = time.monotonic()
        self.last_progress = self.created
        self.t0 = 0.0                            # wall time of releasing step 0 [s]
        self.cpu0 = 0.0                          # CPU time of this process then [s]
        self.rt_origin = 0.0                     # real time: wall time of step 0's deadline
        self.pending_release = False
        self.overruns = 0
        self.release_times = np.zeros(total)      # wall time of each release [s]
        self.exit_code = EXIT_COMPLETED
        self.next_progress = 0.0                 # wall time of the next progress line [s]
        self.spin_timeout = 0.05                 # [s]; shortened to the next slot when waiting
        self.subscribe(t.STEP_DONE, self.on_step_done)
        for node, topic in REPORTS.items():      # the others report by their last output
            if topic != t.STEP_DONE and node in self.participants:
                self.subscribe(topic, lambda payload, node=node: self.on_report(node, payload),
                               raw=True)
        self.node_exit_reported = False
        if os.environ.get(NODE_EXITS):
            signal.signal(signal.SIGUSR1, self._on_node_exit)

    def expected_subscribers(self, topic):
        if topic == t.STEP:
            return len([n for n in t.TOPICS[t.STEP].subscribers if n in self.participants]) + \
                (1 if 'recorder' in self.participants else 0)
        return super().expected_subscribers(topic)

    # -- barrier --------------------------------------------------------------------------
    def on_step_done(self, msg):
        if self.finished:
            return
        if msg.step == READY:
            self.ready_nodes.add(msg.node)
            return
        if REPORTS.get(msg.node) == t.STEP_DONE and msg.node in self.barrier.done:
            self._report(msg.step, msg.node)

    def on_report(self, node: str, payload: bytes):
        """A message that may be `node`'s last output of its step (clock.REPORTS)."""
        step = reported_step(node, payload)
        if step is not None and not self.finished:
            self._report(step, node)

    def _report(self, step: int, node: str):
        self.barrier.report(step, node)
        self.last_progress = time.monotonic()
        self.try_release()

    def release(self, step: int):
        now = self.release_times[step] = time.monotonic()
        self.step_pub.publish(msgs.step_msg(self.schedule, step))
        if step == self.barrier.total_steps - 1 or (
                step % self.params['clock_publish_every'] == 0 and self.clock_has_listeners(now)):
            self.clock_pub.publish(msgs.clock_msg(self.schedule, step))

    def clock_has_listeners(self, now: float) -> bool:
        """Whether /clock has a subscriber, asked of DDS at most every
        CLOCK_LISTENERS_REFRESH s of wall time (now [s], monotonic)."""
        if now - self.clock_asked >= CLOCK_LISTENERS_REFRESH:
            self.clock_asked = now
            self.clock_listened = self.clock_pub.get_subscription_count() > 0
        return self.clock_listened

    def try_release(self):
        if self.barrier.finished:
            self.end('completed', EXIT_COMPLETED)
            return
        if not self.barrier.can_advance() or self.barrier.current >= self.barrier.total_steps - 1:
            return
        if self.realtime:
            k = self.barrier.current
            now = time.monotonic()
            if k == 0:
                # step 0 carries the start-up (MoorDyn's static solve, loading compiled
                # code): the wall clock starts when it is done
                self.rt_origin = now - self.schedule.dt_con
            deadline = self.rt_origin + (k + 1) * self.schedule.dt_con
            if now > deadline:
                self.overruns += 1
                self.event(k, 'overrun', f'step {k} finished {(now - deadline) * 1e3:.3f} ms '
                                         f'after its deadline ({self.overruns} overruns so far)')
                self.rt_origin = now - (k + 1) * self.schedule.dt_con   # pace on from here
            elif now < deadline:
                self.pending_release = True      # poll() releases it on time
                self.spin_timeout = deadline - now
                return
        self.release_next()

    def release_next(self):
        self.pending_release = False
        self.spin_timeout = 0.05
        self.release(self.barrier.advance())

    # -- polling from the spin loop: start, pacing, timeouts --------------------------------
    def _on_node_exit(self, signum, frame):
        self.node_exit_reported = True          # handled in poll, outside the handler

    def _fault_for_node_exit(self) -> None:
        self.node_exit_reported = False
        try:
            lines = open(os.environ[NODE_EXITS]).read().splitlines()
        except OSError:
            return
        for line in lines:
            node, _, how = line.partition(' ')
            if node in self.participants:
                self.fault(self.barrier.current, f"{node}'s process ended ({how})")
                return

    def poll(self):
        now = time.monotonic()
        if self.finished:
            return
        if self.node_exit_reported:
            self._fault_for_node_exit()
            return
        if not self.started:
            missing = [p for p in self.participants if p not in self.ready_nodes]
            if not missing and self.step_pub.get_subscription_count() >= \
                    self.expected_subscribers(t.STEP):
                self.started = True
                self.t0 = self.last_progress = time.monotonic()
                self.cpu0 = time.process_time()
                self.next_progress = self.t0 + self.params['progress_every']
                self.get_logger().info(f'all participants ready; running '
                                       f'{self.barrier.total_steps} steps')
                self.release(0)
            elif now - self.created > self.params['startup_timeout']:
                who = ', '.join(missing) if missing else (
                    f'{t.STEP} has {self.step_pub.get_subscription_count()} of '
                    f'{self.expected_subscribers(t.STEP)} subscribers')
                self.fault(0, f'participants never became ready within '
                              f'{self.params["startup_timeout"]} s: {who}')
            return
        if self.pending_release and now >= self.rt_origin + (self.barrier.current + 1) * \
                self.schedule.dt_con:
            self.release_next()
            return
        if now >= self.next_progress:
            self.report_progress(now)
        if now - self.last_progress > self.params['step_timeout']:
            k = self.barrier.current
            missing = self.barrier.missing() or self.barrier.unfinished()
            self.fault(k, f'no report of step {k} from {", ".join(missing)} within '
                          f'{self.params["step_timeout"]} s')

    def report_progress(self, now: float) -> None:
        """A log line (which the launcher echoes) every `progress_every` s of wall time."""
        self.next_progress = now + self.params['progress_every']
        k, total = self.barrier.current, self.barrier.total_steps
        lab = k * self.schedule.dt_con
        self.get_logger().info(
            f'progress: step {k} of {total} ({100 * k / total:.0f} %), {lab:.1f} s lab time, '
            f'{lab / (now - self.t0):.2f}x real time'
            + (f', {self.overruns} overruns' if self.realtime else ''))

    # -- the end of a run -----------------------------------------------------------------
    def _on_event(self, msg):
        if msg.node == self.get_name() or self.finished:
            return
        if msg.kind == 'fault':
            self.end(f'fault in {msg.node} at step {msg.step}: {msg.reason}', EXIT_FAULT)
        elif msg.kind == 'safe_stop':
            self.end(f'safe stop by {msg.node} at step {msg.step}: {msg.reason}',
                     EXIT_SAFE_STOP)

    def reject(self, topic: str, payload: bytes, exc: ValueError) -> None:
        """A report the clock cannot read ends the run at once, with the fault naming the
        topic (RthsNode.reject) as the run's end reason."""
        first = not self._rejected
        super().reject(topic, payload, exc)
        if first:
            self.end(f'fault in {self.node_name}: rejected a message on {topic} '
                     f'({len(payload)} bytes): {exc}', EXIT_FAULT)

    def fault(self, step: int, reason: str):
        self.event(step, 'fault', reason)
        self.end(f'fault at step {step}: {reason}', EXIT_FAULT)

    def end(self, reason: str, code: int):
        if self.finished:
            return
        self.exit_code = code
        if self.started:
            wall = time.monotonic() - self.t0
            cpu = time.process_time() - self.cpu0   # all nodes of this process, all threads
            spacing = np.diff(self.release_times[:self.barrier.current + 1]) * 1e3
            p50, p99, worst = (np.percentile(spacing, [50, 99, 100]) if spacing.size
                               else (0.0, 0.0, 0.0))
            self.event(self.barrier.current, 'timing',
                       f'wall_time_s={wall:.6f} process_cpu_s={cpu:.6f} '
                       f'steps={self.barrier.current + 1} '
                       f'overruns={self.overruns} step_p50_ms={p50:.4f} '
                       f'step_p99_ms={p99:.4f} step_max_ms={worst:.4f}')
        self.event(self.barrier.current, 'end', reason)
        self.event_pub.wait_for_all_acked()
        self.get_logger().info(f'run ended at step {self.barrier.current}: {reason}')
        self.finished = True


def main(args=None):
    return spin_node(ClockNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
