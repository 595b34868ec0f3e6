"""Nodes of the graph composed in one process on one EventsExecutor, all six by default:

    composed [--dds] [--nodes clock,wec_body,...] --ros-args --params-file FILE

The loop topics go from node to node inside the process (rths_nodes.nodes.intra_process),
or with --dds through Fast DDS as between processes.  With --nodes the process holds only
those (the target side of a host/target split, say) and meets the rest through DDS.  Same
bytes as the six-process graph in every case; used by `scripts/rths_launch.sh --composed`,
`--host-target` and the benchmark."""
import argparse
import sys

from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.utilities import remove_ros_args

from ..config import ConfigError
from .actuator_node import ActuatorNode
from .clock_node import ClockNode
from .common import leave, running, start_process
from .intra_process import IntraProcessBus
from .mooring_node import MooringNode
from .rate_transition_node import RateTransitionNode
from .recorder_node import RecorderNode
from .wec_body_node import WecBodyNode

NODE_CLASSES = {'recorder': RecorderNode, 'mooring': MooringNode, 'actuator': ActuatorNode,
                'rate_transition': RateTransitionNode, 'wec_body': WecBodyNode,
                'clock': ClockNode}        # created in this order: the clock last
# Intra-process deliveries (~100 steps) between two turns of the executor, whose spin_once
# costs ~80 us even when it has nothing to do.
DELIVERIES_PER_SPIN = 2000


def _node_list(text: str) -> list[str]:
    names = [n.strip() for n in text.split(',') if n.strip()]
    unknown = [n for n in names if n not in NODE_CLASSES]
    if unknown:
        raise argparse.ArgumentTypeError(f'unknown node {", ".join(unknown)} (the nodes are '
                                         f'{", ".join(NODE_CLASSES)})')
    if 'clock' not in names:
        raise argparse.ArgumentTypeError('the clock must be in the composed process: it '
                                         'decides when the run ends')
    return names


def main(args=None):
    argv = sys.argv if args is None else args
    parser = argparse.ArgumentParser(prog='composed', description=__doc__.splitlines()[0])
    parser.add_argument('--dds', action='store_true',
                        help='carry the loop topics through DDS, not within the process')
    parser.add_argument('--nodes', type=_node_list, default=list(NODE_CLASSES),
                        help='comma-separated nodes to run here (default: all six)')
    options = parser.parse_args(remove_ros_args(argv)[1:])
    start_process(argv)
    nodes = []
    executor = None
    code = 0
    try:
        bus = None if options.dds else IntraProcessBus(options.nodes)
        try:
            nodes = [cls(bus) for name, cls in NODE_CLASSES.items() if name in options.nodes]
        except ConfigError as exc:
            print(f'configuration error: {exc}')
            return 2
        executor = EventsExecutor()
        for node in nodes:
            node.process_nodes = len(nodes)
            executor.add_node(node)
        clock = nodes[-1]
        while running(nodes):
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
        leave(executor, nodes)
    return code


if __name__ == '__main__':
    raise SystemExit(main())
