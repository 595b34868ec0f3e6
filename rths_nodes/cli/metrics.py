"""`rths metrics RUN.mcap [--reference REF.mcap] [--json] [--plots DIR]`: how accurate a
hybrid run is (rths_nodes.run_metrics)."""
from __future__ import annotations

import json
import sys

from ..command_paths import OutputPathError, check_output_folder
from ..recording.reader import RecordingError


def add_arguments(parser) -> None:
    parser.add_argument('recording', metavar='RUN.mcap', help='a run of the rig')
    parser.add_argument('--reference', metavar='REF.mcap',
                        help='the reference solution of the same run (rths reference)')
    parser.add_argument('--json', action='store_true', help='print every figure as JSON')
    parser.add_argument('--plots', metavar='DIR', help='write the figures as PNG into DIR')
    parser.add_argument('--force', action='store_true',
                        help='write --plots into a folder that is not empty (default: refuse)')


def _line(name: str, f: dict) -> str:
    return (f'{name:<24} J1 {f["j1_delay_ms"]:7.2f} ms   J2 {f["j2_nrms_percent"]:6.2f} %   '
            f'J3 {f["j3_peak_percent"]:6.2f} %')


def text(report: dict) -> str:
    lines = ['force tracking (against the command):']
    for kind, f in report['force_tracking'].items():
        lines.append('  ' + _line(f'{kind} force', f) +
                     f'   TI {f["tracking_indicator_final"]:.4g} N²')
    host = report['host']
    lines.append(f'host: {host["commands_without_their_answer"]} of {host["commands"]} '
                 'commands made before their host answer'
                 + (f', {host["host_late_steps"]} late steps (late_host: {host["late_host"]})'
                    if 'host_late_steps' in host else '')
                 + (f', {host["overruns"]} real-time overruns' if 'overruns' in host else ''))
    for name, f in report.get('against_reference', {}).items():
        if name == 'heave':
            lines.append('against the reference:')
        lines.append('  ' + _line(name, f) +
                     f'   4σ {f["significant_difference_percent"]:+.2f} %')
    return '\n'.join(lines)


def run(args) -> int:
    from ..run_metrics import accuracy, plot_accuracy
    try:
        if args.plots:
            check_output_folder(args.plots, args.force, '--plots')
        report = accuracy(args.recording, args.reference)
        if args.plots:
            report['plots'] = [str(p) for p in plot_accuracy(args.recording, args.reference,
                                                            args.plots)]
    except (OutputPathError, RecordingError, ValueError, OSError) as exc:
        print(f'rths metrics: {exc}', file=sys.stderr)
        return 2
    print(json.dumps(report, indent=1) if args.json else text(report))
    return 0
