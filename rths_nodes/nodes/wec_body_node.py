"""`wec_body` node: the body proxy.  Step k needs the clock's step and the wrench of k−1."""
import numpy as np

from .. import messages as msgs
from .. import topics as t
from ..body import WecBody
from ..recording.cdr import stamp_and_step
from ..waves import ExcitationTable
from .common import RthsNode, spin_node


class WecBodyNode(RthsNode):
    def __init__(self, bus=None):
        super().__init__('wec_body', bus)
        table = ExcitationTable.from_csv(self.config.resolve_path(self.params['excitation_file']))
        self.core = WecBody(self.params, self.schedule, table)
        self.state_pub = self.publisher(t.BODY_STATE)
        self.released = -1
        self.wrenches: dict[int, np.ndarray] = {}
        self.subscribe(t.STEP, self.on_step, raw=True)
        self.subscribe(t.BODY_WRENCH, self.on_wrench)
        self.start_ready_handshake()

    def on_step(self, payload: bytes):
        """rths/step: its step index is all the body reads of it (straight from the bytes,
        ~1.7 us cheaper than decoding the message)."""
        self.mark_started()
        self.released = max(self.released, stamp_and_step(payload)[1])
        self.advance()

    def on_wrench(self, msg):
        self.wrenches[msg.step] = np.array(msg.wrench)
        self.advance()

    def advance(self):
        while True:
            k = 0 if self.core.last_step is None else self.core.last_step + 1
            if k > self.released or (k > 0 and k - 1 not in self.wrenches):
                return
            out = self.core.step(k, self.wrenches.pop(k - 1, None))
            self.state_pub.publish(msgs.body_state_msg(self.schedule, out))   # its report


def main(args=None):
    return spin_node(WecBodyNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
