"""`mooring` node: MoorDyn, one integration step per fairlead state (exchange steps only).

`added_delay` [s] holds every answer back by that much wall time, to rehearse a host PC
slower than this one (real-time mode: what the rate transition's `late_host` policy does).
"""
import time

from .. import messages as msgs
from .. import topics as t
from ..mooring import Mooring, MooringError
from .common import RthsNode, spin_node


class MooringNode(RthsNode):
    def __init__(self, bus=None):
        super().__init__('mooring', bus)
        # MoorDyn's working directory is the core's own: removed when the node closes
        self.core = Mooring(self.config.resolve_path(self.params['input_file']), self.schedule,
                            self.params['fail_on_tension'])
        self.force_pub = self.publisher(t.FAIRLEAD_FORCE)
        self.failed = False
        self.subscribe(t.FAIRLEAD_STATE, self.on_state)
        self.start_ready_handshake()

    def on_state(self, msg):
        self.mark_started()
        if self.failed:
            return
        sample = msgs.fairlead_sample(msg)
        try:
            answers = [self.core.start(sample)] if sample.exchange == 0 else []
            answers.append(self.core.step(sample))
        except MooringError as exc:
            self.failed = True
            self.event(sample.step, 'fault', str(exc))
            return
        if self.params['added_delay'] > 0:
            time.sleep(self.params['added_delay'])
        for answer in answers:     # the last, answering the next exchange, is its report
            self.force_pub.publish(msgs.fairlead_force_msg(self.schedule, answer))

    def on_end(self, msg):
        if self.core.exchanges:
            self.event(msg.step, 'timing', f'moordyn_exchanges={self.core.exchanges} '
                       f'moordyn_s_per_exchange={self.core.solve_time / self.core.exchanges:.9f}')
        self.finish()

    def close(self):
        self.core.close()


def main(args=None):
    return spin_node(MooringNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
