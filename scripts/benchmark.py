#!/usr/bin/env python3
"""Real-time factor of the virtual RTHS four ways, side by side, for the default case.

    .venv/bin/python scripts/benchmark.py [--duration 60] [--realtime 10] [--skip-graph]

1. engine: the cores stepped in one process, no DDS (recording to MCAP, and without): in its
   compiled loop, 500 steps and their host exchanges per call (rths_nodes.engine_loop), and
   the cores stepped one step at a time through Python, as the nodes step them;
2. composed: the six rclpy nodes in one process on one EventsExecutor, the loop topics
   delivered within the process (as rclcpp's intra-process manager does), and again with
   them carried through Fast DDS;
3. host + target: the mooring in a process of its own, the other five composed (and, in
   real-time mode, the two in network namespaces of their own, talking UDP over a veth
   pair: scripts/two_hosts.py, needs root);
4. separate: the six nodes as six processes (scripts/rths_launch.sh), and beside it what one
   DDS hop between two processes costs on this machine (scripts/dds_hop.py): a lock-step step
   is at least four hops in a row.
For each: real-time factor (lab time / wall time of the stepping), per-step wall time
p50/p99, and MoorDyn's cost per exchange; the engine's step 0 (MoorDyn's initial static
solve, numba's cached-code load) is listed apart.  Targets on an idle 2-core machine:
separate >= 2x (>= 1x on a busy one), composed >= 20x, engine >= 150x (issue 13; >= 50x with
the radiation memory on, issue 11), and recording to MCAP costing <= 25 % of the engine's
speed.  Then the graphs in
real-time mode: overruns of the 2 ms slots, p99 and longest step, and the host latency the
rate transition measured; six processes also under SCHED_FIFO (--rt-priority 10) where that
is permitted; and, in the same run, before and after those rows, a bare Python loop paced
like the clock with 0.2 ms of work per slot, the machine's own jitter, with the graphs'
overruns as ratios to the two loops' mean (targets: one process <= 2x, host + target <= 3x;
the host's stalls drift: three bare loops of 30 000 slots in a row missed 0, 2 and 10).
The body's cost per control step for each radiation model (the state-space memory, the
default; constant coefficients; the direct convolution), and the engine and the one-process
graph again with constant coefficients, as every recording before 2026-12-15 ran (targets
with the memory on: engine >= 50x, one process >= 10x, issue 11).
"""
import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rths_nodes.config import load_config  # noqa: E402
from rths_nodes.engine import CHUNK_STEPS, Engine  # noqa: E402
from rths_nodes.recording.reader import read_messages  # noqa: E402

LAUNCH = ['bash', str(ROOT / 'scripts' / 'rths_launch.sh')]


CONSTANT = {'wec_body': {'radiation': 'constant'}}   # the radiation before 2026-12-15


def engine_row(duration, record, workdir, overrides=None, compiled=True):
    config = load_config(overrides={'clock': {'duration': duration}, **(overrides or {})})
    out = Path(workdir) / 'engine.mcap' if record else None
    result = Engine(config, out, workdir, compiled=compiled).run()
    times = np.array(result.step_times) * 1e3
    # stepping wall time; step 0 includes MoorDyn's initial static solve, reported apart;
    # loading the compiled loop from numba's cache is not stepping (as the nodes' warm-up)
    return {'rtf': result.steps * config.schedule().dt_con / (times.sum() / 1e3),
            'start': times[0] + result.load_time * 1e3,
            'p50': np.percentile(times, 50), 'p99': np.percentile(times, 99),
            'moordyn': result.mooring_time / max(result.exchanges, 1) * 1e6}


def body_cost(radiation, steps=5000):
    """The body's wall time per control step [µs] with `radiation`, the line's static wrench
    held (wave excitation, RK4, memory, tracking: what wec_body does each step)."""
    from rths_nodes.body import WecBody
    body = WecBody.from_config(load_config(overrides={'wec_body': {'radiation': radiation}}))
    wrench = body.static_line_wrench()
    body.step(0, None)
    for k in range(1, 200):                 # compiled, cached wave block, memory filled
        body.step(k, wrench)
    start = time.perf_counter()
    for k in range(200, 200 + steps):
        body.step(k, wrench)
    return (time.perf_counter() - start) / steps * 1e6


def timing_events(path):
    from rclpy.serialization import deserialize_message
    from rths_interfaces.msg import RunEvent
    fields = {}
    for _, _, payload in read_messages(path, ['rths/event']):
        event = deserialize_message(payload, RunEvent)
        if event.kind == 'timing':
            fields.update(dict(item.split('=') for item in event.reason.split()))
    return fields


def _launch(argv, env, what):
    proc = subprocess.run(argv, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f'{what} failed:\n{proc.stdout}\n{proc.stderr}')


def graph_row(duration, workdir, *launch_args):
    name = ''.join(c if c.isalnum() or c in '-_' else '_' for c in ''.join(launch_args))
    out = Path(workdir) / f'graph{name}.mcap'
    _launch([*LAUNCH, '--duration', str(duration), '--out', str(out), *launch_args],
            dict(os.environ, RTHS_SKIP_SETUP='1'), ' '.join(launch_args) or 'six processes')
    return timing_row(out)


def two_hosts_row(duration, workdir, *launch_args):
    """Target and host sides in two network namespaces (scripts/two_hosts.py), UDP between
    them; None where this machine cannot make namespaces."""
    from two_hosts import Unavailable, dds_environment, two_hosts
    out = Path(workdir) / f'two_hosts{"".join(launch_args)}.mcap'
    run = ['--duration', str(duration), *launch_args]
    env = dict(os.environ, RTHS_SKIP_SETUP='1', ROS_DOMAIN_ID='77')
    try:
        with two_hosts() as sides:
            host = subprocess.Popen(sides['host'].command(
                [*LAUNCH, '--side', 'host', '--out', str(out) + '.host', *run]),
                env=dds_environment(env, sides['target']), stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL)
            try:
                _launch(sides['target'].command([*LAUNCH, '--side', 'target', '--out',
                                                 str(out), *run]),
                        dds_environment(env, sides['host']), 'the two-host run')
            finally:
                host.wait(timeout=30)
    except Unavailable as exc:
        print(f'(two hosts: skipped, {exc})')
        return None
    return timing_row(out)


def _fifo_allowed():
    """Whether this process may use the real-time scheduling policy (--rt-priority)."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        return True
    except PermissionError:
        print('(SCHED_FIFO: not permitted here, row skipped)')
        return False


def bare_loop(seconds, work_s=2e-4, dt=0.002):
    """The machine's own jitter: a Python loop paced like the clock node (wait for the slot's
    release, do `work_s` [s] of busy work, an overrun when it ends after the slot's 2 ms
    deadline, paced on from there).  Returns the overruns, the slots and the p99 lateness of
    the wake-ups [ms]."""
    steps = int(round(seconds / dt))
    late = np.empty(steps)
    overruns = 0
    origin = time.monotonic()
    for k in range(steps):
        release = origin + k * dt
        wait = release - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        woke = time.monotonic()
        late[k] = woke - release
        while time.monotonic() - woke < work_s:
            pass
        end = time.monotonic()
        if end > release + dt:
            overruns += 1
            origin = end - (k + 1) * dt
    return {'overruns': overruns, 'steps': steps, 'p99': float(np.percentile(late, 99)) * 1e3}


def timing_row(out):
    f = timing_events(out)
    steps = int(f['steps'])
    return {'rtf': steps * 0.002 / float(f['wall_time_s']), 'start': float('nan'),
            'p50': float(f['step_p50_ms']),
            'p99': float(f['step_p99_ms']),
            'max': float(f['step_max_ms']),
            'overruns': int(f['overruns']), 'steps': steps,
            # CPU of the clock's process per step [us]: all nodes of a composed process
            'cpu': float(f.get('process_cpu_s', 'nan')) / steps * 1e6,
            'latency': (f.get('host_latency_steps_min', '-'),
                        f.get('host_latency_steps_max', '-')),
            'moordyn': float(f.get('moordyn_s_per_exchange', 'nan')) * 1e6}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='lab time per run [s]')
    parser.add_argument('--skip-graph', action='store_true')
    parser.add_argument('--realtime', type=float, default=10.0, metavar='S',
                        help='lab time of the real-time-mode runs [s] (0: none)')
    args = parser.parse_args()
    rows = []
    paced = []
    with tempfile.TemporaryDirectory() as workdir:
        engine_row(0.1, False, workdir)    # compiles numba's cache if a change emptied it
        rows.append(('engine (no recording)', 150, engine_row(args.duration, False, workdir)))
        rows.append(('engine (MCAP)', 0, engine_row(args.duration, True, workdir)))
        rows.append(('  cores step by step', 0,
                     engine_row(args.duration, False, workdir, compiled=False)))
        rows.append(('engine, constant radiation', 0,
                     engine_row(args.duration, False, workdir, CONSTANT)))
        costs = {radiation: body_cost(radiation)
                 for radiation in ('state_space', 'constant', 'convolution')}
        if not args.skip_graph:
            rows.append(('graph, one process', 20,
                         graph_row(args.duration, workdir, '--composed')))
            constant = Path(workdir) / 'constant.yaml'
            constant.write_text('wec_body:\n  ros__parameters:\n    radiation: constant\n')
            rows.append(('  same, constant radiation', 0,
                         graph_row(args.duration, workdir, '--composed', '--config',
                                   str(ROOT / 'config' / 'default.yaml'), '--config',
                                   str(constant))))
            rows.append(('  same, DDS inside', 0,
                         graph_row(args.duration, workdir, '--composed', '--dds')))
            rows.append(('graph, host + target', 0,
                         graph_row(args.duration, workdir, '--host-target')))
            rows.append(('  same, over UDP (netns)', 0,
                         two_hosts_row(args.duration, workdir)))
            rows.append(('graph, six processes', 2, graph_row(args.duration, workdir)))
            from dds_hop import measure
            hop = measure()
            if args.realtime > 0:
                rt = ('--mode', 'realtime')
                baseline = bare_loop(args.realtime)
                paced.append(('graph, one process',
                              graph_row(args.realtime, workdir, '--composed', *rt)))
                paced.append(('graph, host + target',
                              graph_row(args.realtime, workdir, '--host-target', *rt)))
                paced.append(('  same, over UDP (netns)',
                              two_hosts_row(args.realtime, workdir, *rt)))
                paced.append(('graph, six processes', graph_row(args.realtime, workdir, *rt)))
                if _fifo_allowed():
                    paced.append(('  same, SCHED_FIFO 10', graph_row(
                        args.realtime, workdir, *rt, '--rt-priority', '10')))
                after = bare_loop(args.realtime)      # the host's jitter drifts: again
    print(f'default case, {args.duration:g} s lab time = {int(args.duration / 0.002)} steps, '
          f'{os.cpu_count()} cores')
    print(f'{"configuration":28s} {"RTF":>8s} {"target":>7s} {"p50 ms":>8s} {"p99 ms":>8s} '
          f'{"MoorDyn us/exch":>16s} {"step 0 ms":>10s} {"CPU us/step":>12s}')
    for name, target, r in rows:
        if r is None:
            continue
        goal = f'{target:6d}x' if target else f'{"-":>7s}'
        print(f'{name:28s} {r["rtf"]:7.2f}x {goal} {r["p50"]:8.3f} {r["p99"]:8.3f} '
              f'{r["moordyn"]:16.1f} {r["start"]:10.1f} {r.get("cpu", math.nan):12.1f}')
    print('RTF = lab time / wall time of the stepping (engine: sum of step times; graph: the '
          "clock's wall time from releasing step 0 to the end); p50/p99: wall time per step "
          f'(the compiled engine: per chunk of {CHUNK_STEPS} steps, shared); CPU: of the '
          "clock's process from step 0 to the end, per step (all nodes of a composed process; "
          'the clock alone in six processes): on a shared host less swayed by other tenants '
          'than the wall time.')
    rtf = {name: r['rtf'] for name, _, r in rows if r is not None}
    bare, recorded = rtf['engine (no recording)'], rtf['engine (MCAP)']
    print(f'recording costs {100 * (1 - recorded / bare):.0f} % of the engine\'s speed '
          '(target <= 25 %, issue 13)')
    print('body per control step: ' + ', '.join(f'{name} {us:.1f} us'
                                                 for name, us in costs.items()))
    if not args.skip_graph:
        from dds_hop import summary
        print(summary(hop))
    if paced:
        print(f'\nreal-time mode, {args.realtime:g} s lab time, slots of 2 ms')
        print(f'{"configuration":24s} {"overruns":>14s} {"p99 ms":>8s} {"max ms":>8s} '
              f'{"host latency [steps]":>21s}')
        for name, r in paced:
            if r is None:
                continue
            print(f'{name:24s} {r["overruns"]:6d} / {r["steps"]:5d} {r["p99"]:8.3f} '
                  f'{r["max"]:8.1f} {r["latency"][0]:>16s} - {r["latency"][1]}')
        print(f'{"bare Python loop":24s} {baseline["overruns"]:6d} / {baseline["steps"]:5d} '
              f'{baseline["p99"]:8.3f}   (0.2 ms of work per slot, paced as the clock is; '
              'p99: lateness of its wake-ups)')
        print(f'{"  again, after the graphs":24s} {after["overruns"]:6d} / {after["steps"]:5d} '
              f'{after["p99"]:8.3f}')
        print('overruns include step 1, which follows the start-up; max: the longest step, '
              'step 0 (MoorDyn\'s static solve) included.')
        # the ratios against the two bare loops' mean: one bare run of 30 000 slots here
        # missed 0, 2 and 10 in three runs in a row, so one count alone says little
        mean = (baseline['overruns'] + after['overruns']) / 2
        base = max(mean, 1)
        against = f'; bare loop before and after: {baseline["overruns"]}, {after["overruns"]}' \
            + ('' if mean else ', none: ratio against 1')
        for name, goal in (('graph, one process', 2), ('graph, host + target', 3)):
            r = dict(paced).get(name)
            if r is not None:
                print(f'{name}: overruns {r["overruns"] / base:.1f}x the bare loops\' mean '
                      f'(target <= {goal}x{against})')


if __name__ == '__main__':
    main()
