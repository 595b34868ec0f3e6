"""`rate_transition` node: sends the fairlead state every N steps, commands every step.

Lock-step mode: step k waits for the host answers the schedule says it uses (deterministic
host latency).  Real-time mode: step k uses whatever answers have arrived; a step whose
answer has not arrived host_latency_steps after its exchange is late, and `late_host` says
what it commands: `predict` past the late answer, `hold` the last command, or `wait` for the
answer before commanding (the loop slows down; the clock records the overruns).  The latency
each answer really had (in control steps) and the number of late steps are published as a
'timing' event at the end of the run, and every force command carries latest_target_step.
"""
import numpy as np

from .. import messages as msgs
from .. import topics as t
from ..rate_transition import RateTransition
from .common import RthsNode, spin_node


class RateTransitionNode(RthsNode):
    def __init__(self, bus=None):
        super().__init__('rate_transition', bus)
        self.core = RateTransition.from_config(self.config)
        self.realtime = self.params['mode'] == 'realtime'
        self.late_host = self.params['late_host']
        self.late_steps = 0                  # real time: steps whose host answer was late
        self._last_late = -1
        self.state_pub = self.publisher(t.FAIRLEAD_STATE)
        self.command_pub = self.publisher(t.FORCE_COMMAND)
        self.bodies = {}
        self.answers = {}
        self.next_target = 0                 # target_step of the next answer to take in
        self.latencies: list[int] = []       # control steps from exchange to use [steps]
        self.next_step = 0
        self.subscribe(t.BODY_STATE, self.on_body)
        self.subscribe(t.FAIRLEAD_FORCE, self.on_answer)
        self.start_ready_handshake()

    def on_body(self, msg):
        self.mark_started()
        sample = self.core.fairlead_sample(msg.step, msg.measured_fairlead_position,
                                           msg.measured_fairlead_velocity)
        if sample is not None:   # to the host at once: its answer may be needed this step
            self.state_pub.publish(msgs.fairlead_state_msg(self.schedule, sample))
        self.bodies[msg.step] = msg
        self.advance()

    def on_answer(self, msg):
        self.answers[msg.target_step] = msgs.mooring_answer(msg)
        self.advance()

    def take_answer(self, step: int) -> None:
        answer = self.answers.pop(self.next_target)
        self.core.receive(answer)
        if self.next_target:
            self.latencies.append(step - answer.step)
        self.next_target += self.schedule.exchange_every

    def advance(self):
        while self.next_step in self.bodies:
            k = self.next_step
            late = False
            if self.realtime:
                if k == 0 and 0 not in self.answers:
                    return                   # nothing to command with before the first force
                while self.next_target in self.answers and self.next_target <= k + \
                        self.schedule.exchange_every:
                    self.take_answer(k)
                late = self.core.is_late(k)
                if late:
                    self.late_steps += k != self._last_late     # once per step
                    self._last_late = k
                    if self.late_host == 'wait':
                        return               # on_answer comes back here
            else:
                needed = self.core.needed_answers(k)
                if any(n not in self.answers for n in needed):
                    return
                for _ in needed:
                    self.take_answer(k)
            self.bodies.pop(k)
            hold = late and self.late_host == 'hold'
            self.command_pub.publish(msgs.force_command_msg(self.schedule,   # its report
                                                            self.core.command(k, hold)))
            self.next_step += 1

    def on_end(self, msg):
        if self.latencies:
            lat = np.array(self.latencies)
            self.event(msg.step, 'timing', f'host_latency_steps_min={lat.min()} '
                       f'host_latency_steps_p50={np.median(lat):g} '
                       f'host_latency_steps_max={lat.max()} exchanges={lat.size} '
                       f'host_late_steps={self.late_steps} late_host={self.late_host}')
        self.finish()


def main(args=None):
    return spin_node(RateTransitionNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
