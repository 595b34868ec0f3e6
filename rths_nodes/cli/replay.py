"""`rths replay`: republish a recorded run on its topics, or verify it by re-execution.

    rths replay RUN.mcap [--topics T ...] [--start B] [--end B] [--rate R | --lockstep]
                [--clock] [--wait-for-subscribers N]
    rths replay --verify RUN.mcap [--node NAME] [--config OVERRIDE.yaml ...]

A bound B is a step (250) or a simulated lab time with its unit (0.5s, 500ms).  Replay exits
0 when every selected message was published; verify exits 0 when every re-executed output is
byte-identical to the recorded one, 1 at the first difference (printed with its step, topic
and field), 2 when the file or the configuration cannot be used.  A file cut short is used up
to its readable prefix, with the warning every reader gives, and either exits 1.
"""
from __future__ import annotations

import argparse
import logging
import os
import sys

from ..config import ConfigError
from ..recording.reader import RecordingError, reports_cut_files

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('mcap', metavar='RUN.mcap', help='the recording (never modified)')
    parser.add_argument('--verify', action='store_true',
                        help='re-execute node cores on the recorded inputs and compare their '
                        'outputs byte for byte instead of publishing')
    parser.add_argument('--node', action='append', metavar='NAME',
                        help='verify: only this node (wec_body, rate_transition, mooring, '
                        'actuator); repeatable; default all the run had')
    parser.add_argument('--config', action='append', default=[], metavar='OVERRIDE.yaml',
                        help='verify: parameter file merged over the recorded configuration '
                        '(check the recording against a different configuration); repeatable')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='replay only these topics (default: all recorded)')
    parser.add_argument('--start', metavar='B',
                        help='first step to replay: a step (250) or lab time (0.5s)')
    parser.add_argument('--end', metavar='B',
                        help='last step to replay (inclusive): a step or lab time')
    pace = parser.add_mutually_exclusive_group()
    pace.add_argument('--rate', type=float, default=1.0, metavar='R',
                      help='pace at R times real time (default 1.0, as ros2 bag play)')
    pace.add_argument('--lockstep', action='store_true',
                      help='as fast as every subscriber acknowledges each step, never dropping '
                      'one (reliable QoS)')
    parser.add_argument('--clock', action='store_true',
                        help='also publish /clock (rosgraph_msgs/Clock) at each step\'s time')
    parser.add_argument('--wait-for-subscribers', type=int, default=0, metavar='N',
                        help='before the first step, wait until each topic has N subscribers')
    parser.add_argument('--subscriber-timeout', type=float, default=30.0, metavar='S',
                        help='how long --wait-for-subscribers waits [s] (default 30)')
    parser.add_argument('--ack-timeout', type=float, default=10.0, metavar='S',
                        help='lock-step: give up when a subscriber has not acknowledged a step '
                        'for S seconds (default 10)')


@reports_cut_files
def run(args) -> int:
    logging.basicConfig(level=logging.INFO, format='%(message)s')
    try:
        return _verify(args) if args.verify else _replay(args)
    except (RecordingError, ConfigError, ValueError) as exc:
        print(f'rths replay: {exc}', file=sys.stderr)
        return 2


def _verify(args) -> int:
    from ..replay.verify import verify
    report = verify(args.mcap, args.node, args.config)
    print(report.text())
    return 0 if report.ok else 1


def _replay(args) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from ..replay.recording import Recording
    from ..replay.republish import ReplayError, Republisher
    from ..replay.selection import Pacing, step_range

    rec = Recording(args.mcap)
    topics = rec.check_topics(args.topics)
    selection = step_range(args.start, args.end, rec.dt_con_ns)
    pacing = Pacing(None if args.lockstep else args.rate, rec.dt_con_ns, selection.first)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from ..nodes.dds_profile import use_profile
    use_profile()
    rclpy.init(args=None)
    node = None
    try:
        node = Republisher(rec, topics, clock=args.clock)
        if args.wait_for_subscribers:
            node.wait_for_subscribers(args.wait_for_subscribers, args.subscriber_timeout)
        result = node.replay(selection, pacing, args.ack_timeout)
    except ReplayError as exc:
        print(f'rths replay: {exc}', file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    mode = 'lock-step' if pacing.rate is None else f'{pacing.rate:g}x real time'
    span = (f'steps {result.first_step}..{result.last_step}' if result.steps
            else 'no step in the selection')
    print(f'replayed {result.messages} messages of {len(topics)} topics, {span}, {mode}, '
          f'in {result.wall_time:.2f} s'
          + (f' ({result.late_steps} steps a wall step or more late, worst by '
             f'{result.max_lag * 1e3:.1f} ms)' if result.late_steps else ''))
    return 0
