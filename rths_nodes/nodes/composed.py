"""All six nodes composed in one process on one EventsExecutor (no DDS between processes,
still DDS between nodes): `composed --ros-args --params-file FILE`.  Same bytes as the
six-process graph; used by `scripts/rths_launch.sh --composed` and the benchmark."""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor

from ..config import ConfigError
from .actuator_node import ActuatorNode
from .clock_node import ClockNode
from .common import prepare_process
from .mooring_node import MooringNode
from .rate_transition_node import RateTransitionNode
from .recorder_node import RecorderNode
from .wec_body_node import WecBodyNode

NODE_CLASSES = (RecorderNode, MooringNode, ActuatorNode, RateTransitionNode, WecBodyNode,
                ClockNode)


def main(args=None):
    prepare_process()
    rclpy.init(args=args)
    nodes = []
    code = 0
    try:
        try:
            nodes = [cls() for cls in NODE_CLASSES]
        except ConfigError as exc:
            print(f'configuration error: {exc}')
            return 2
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        clock, recorder = nodes[-1], nodes[0]
        while rclpy.ok() and not (clock.finished and recorder.finished):
            executor.spin_once(timeout_sec=clock.spin_timeout)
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
