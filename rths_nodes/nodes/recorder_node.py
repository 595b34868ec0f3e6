"""`recorder` node: every topic of the run into one MCAP file, as the bytes arrived.

A barrier participant: it reports step k once it holds every message the graph publishes
for k (rths_nodes.recording.ledger), so no step can be lost; the clock lets it trail by
`recorder_lag_steps`.
"""
import os
import time

from .. import topics as t
from ..recording.cdr import stamp_and_step
from ..recording.ledger import StepLedger
from ..recording.writer import RunWriter
from ..config import load_config
from ..run_metadata import run_metadata
from .common import READY, STOPPED_BY, RthsNode, spin_node

FLUSH_EVERY = 500   # steps
# The file closes END_GRACE_S after the end event, so that the end-of-run reports of the other
# nodes get in; while a node in another process has not left yet (its event publisher is
# still there), it waits on, up to END_WAIT_MAX_S [s].
END_GRACE_S = 0.5
END_WAIT_MAX_S = 3.0


class RecorderNode(RthsNode):
    def __init__(self, bus=None):
        super().__init__('recorder', bus)
        out = self.params['output']
        if not out:
            out = os.path.join(os.getcwd(), 'rths_run.mcap')
        run_config = self.config
        if self.params['run_config']:
            # the whole run's configuration, as every node was started with it
            run_config = load_config([self.params['run_config']])
        self.writer = RunWriter(out, run_metadata(run_config, 'graph'),
                                self.params['chunk_size'])
        self.get_logger().info(f'recording to {self.writer.path}')
        self.ledger = StepLedger(self.schedule, self.participants)
        self.closing_at = None
        for name in t.TOPICS:
            self.subscribe(name, lambda payload, name=name: self.on_message(name, payload),
                           raw=True)
        self.start_ready_handshake()

    def on_message(self, topic: str, payload: bytes):
        stamp, step = stamp_and_step(payload)
        if topic == t.STEP_DONE and step == READY:
            return
        self.mark_started()
        self.writer.write(topic, stamp, payload)
        if topic == t.EVENT or self.closing_at is not None:
            return
        for complete in self.ledger.add(step):
            self.step_done(complete)
            if complete % FLUSH_EVERY == 0:
                self.writer.flush()

    def on_end(self, msg):
        # let the end event itself, the others' end-of-run reports (and stragglers of a
        # faulted step) arrive, then close
        if self.closing_at is None:
            self.closing_at = time.monotonic()
            self._closing_timer = self.create_timer(0.05, self._finish_when_others_left)

    def _finish_when_others_left(self):
        waited = time.monotonic() - self.closing_at
        if waited >= END_WAIT_MAX_S or (waited >= END_GRACE_S
                                        and not self.nodes_outside_still_running()):
            self._closing_timer.cancel()
            self.finished = True

    def nodes_outside_still_running(self) -> bool:
        """True while a node of another process still has its event publisher (every node
        has one, and loses it on the way out)."""
        return self.count_publishers(t.EVENT) > self.process_nodes

    def close(self):
        """Close the file; a run stopped by a signal before its end event says so in the
        rths_run_end metadata (the signal and the steps recorded whole)."""
        interrupted = None
        if not self.finished:
            interrupted = {'rths_run_end': {
                'signal': STOPPED_BY[0] if STOPPED_BY else 'an external shutdown',
                'steps': str(self.ledger.next_complete)}}
        self.writer.close(interrupted)
        self.get_logger().info(f'closed {self.writer.path} ({self.writer.count} messages)')


def main(args=None):
    return spin_node(RecorderNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
