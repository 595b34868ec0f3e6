"""All six nodes composed in one process on one EventsExecutor:

    composed [--dds] --ros-args --params-file FILE

The loop topics go from node to node inside the process (rths_nodes.nodes.intra_process),
or with --dds through Fast DDS as between processes.  Same bytes as the six-process graph
either way; used by `scripts/rths_launch.sh --composed` and the benchmark."""
import argparse
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.utilities import remove_ros_args

from ..config import ConfigError
from .actuator_node import ActuatorNode
from .clock_node import ClockNode
from .common import prepare_process
from .intra_process import IntraProcessBus
from .mooring_node import MooringNode
from .rate_transition_node import RateTransitionNode
from .recorder_node import RecorderNode
from .wec_body_node import WecBodyNode

NODE_CLASSES = (RecorderNode, MooringNode, ActuatorNode, RateTransitionNode, WecBodyNode,
                ClockNode)


DELIVERIES_PER_SPIN = 2000    # intra-process deliveries (~100 steps) between turns of the
#                             executor, whose spin_once costs ~80 us even with nothing to do


def main(args=None):
    argv = sys.argv if args is None else args
    parser = argparse.ArgumentParser(prog='composed', description=__doc__.splitlines()[0])
    parser.add_argument('--dds', action='store_true',
                        help='carry the loop topics through DDS, not within the process')
    options = parser.parse_args(remove_ros_args(argv)[1:])
    prepare_process()
    rclpy.init(args=argv)
    nodes = []
    code = 0
    try:
        bus = None if options.dds else IntraProcessBus()
        try:
            nodes = [cls(bus) for cls in NODE_CLASSES]
        except ConfigError as exc:
            print(f'configuration error: {exc}')
            return 2
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        clock, recorder = nodes[-1], nodes[0]
        while rclpy.ok() and not (clock.finished and recorder.finished):
            if bus is not None and bus.deliver(DELIVERIES_PER_SPIN) == DELIVERIES_PER_SPIN:
                executor.spin_once(timeout_sec=0.0)      # more to deliver: a turn for timers
            else:
                # wait for a message through DDS, a timer (pacing, watchdog) or the outside
                executor.spin_once(timeout_sec=clock.spin_timeout)
            if bus is not None:
                bus.refresh_outside()
            clock.poll()
        code = clock.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    raise SystemExit(main())
