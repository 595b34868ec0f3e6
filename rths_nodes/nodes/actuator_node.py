"""`actuator` node: force controller and motor/cable proxy; step k needs the command and the
body state of k."""
from .. import messages as msgs
from .. import topics as t
from ..actuator import Actuator
from .common import RthsNode, spin_node


class ActuatorNode(RthsNode):
    def __init__(self, bus=None):
        super().__init__('actuator', bus)
        self.core = Actuator(self.params, self.schedule)
        self.state_pub = self.publisher(t.ACTUATOR_STATE)
        self.wrench_pub = self.publisher(t.BODY_WRENCH)
        self.commands, self.bodies = {}, {}
        self.next_step = 0
        self.stopped = False
        self.subscribe(t.FORCE_COMMAND, self.on_command)
        self.subscribe(t.BODY_STATE, self.on_body)
        self.start_ready_handshake()

    def on_command(self, msg):
        self.commands[msg.step] = msg
        self.advance()

    def on_body(self, msg):
        self.mark_started()
        self.bodies[msg.step] = msg
        self.advance()

    def advance(self):
        while not self.stopped and self.next_step in self.commands \
                and self.next_step in self.bodies:
            k = self.next_step
            cmd, body = self.commands.pop(k), self.bodies.pop(k)
            out = self.core.step(k, cmd.f_tot, body.fairlead_position, body.fairlead_velocity,
                                 body.measured_fairlead_velocity, body.position[3:])
            self.state_pub.publish(msgs.actuator_state_msg(self.schedule, out))
            if out.safe_stop:        # before the report, so the clock stops at this step
                self.stopped = True
                self.event(k, 'safe_stop', out.safe_stop)
            self.wrench_pub.publish(msgs.body_wrench_msg(self.schedule, out))   # its report
            self.next_step += 1


def main(args=None):
    return spin_node(ActuatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
