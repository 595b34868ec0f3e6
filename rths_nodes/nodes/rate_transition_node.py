"""`rate_transition` node: sends the fairlead state every N steps, commands every step."""
from .. import messages as msgs
from .. import topics as t
from ..rate_transition import RateTransition
from .common import RthsNode, spin_node


class RateTransitionNode(RthsNode):
    def __init__(self):
        super().__init__('rate_transition')
        self.core = RateTransition(self.schedule, self.config.froude(),
                                   self.params['predictor_order'])
        self.state_pub = self.publisher(t.FAIRLEAD_STATE)
        self.command_pub = self.publisher(t.FORCE_COMMAND)
        self.bodies = {}
        self.answers = {}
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

    def advance(self):
        while self.next_step in self.bodies:
            k = self.next_step
            needed = self.core.needed_answers(k)
            if any(n not in self.answers for n in needed):
                return
            for n in needed:
                self.core.receive(self.answers.pop(n))
            self.bodies.pop(k)
            self.command_pub.publish(msgs.force_command_msg(self.schedule, self.core.command(k)))
            self.step_done(k)
            self.next_step += 1


def main(args=None):
    return spin_node(RateTransitionNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
