"""The `rths` command: one entry point; each sub-command is a module of this package
(`rths run` is rths_nodes.cli.run, and so on), as is the launcher's checker (cli.launch).

Each sub-command module provides `add_arguments(parser)` and `run(args) -> int`; it is
imported only when its sub-command is used, so `rths --help` stays fast.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import warnings

DESCRIPTION = """\
Virtual real-time hybrid simulation of a moored wave energy converter: run the rig in one
process, identify the winch actuator from bench tests, diagnose where a model and a
recording differ, and read, plot, replay and verify MCAP recordings.  The ROS 2 node graph
itself is started with scripts/rths_launch.sh.  `rths COMMAND --help` describes each
command and its options."""

SUBCOMMANDS = {
    'run': ('rths_nodes.cli.run', 'run the virtual RTHS in one process (the engine)'),
    'reference': ('rths_nodes.cli.reference',
                  'the monolithic solution (body and MoorDyn coupled directly) a run stands for'),
    'sysid': ('rths_nodes.cli.sysid', 'actuator system identification from bench tests'),
    'diagnose': ('rths_nodes.cli.diagnose', 'locate and model a simulation/recording mismatch'),
    'metrics': ('rths_nodes.cli.metrics',
                'how accurate a hybrid run is: force tracking, and against a reference'),
    'replay': ('rths_nodes.cli.replay', 'republish or verify an MCAP recording'),
    'inspect': ('rths_nodes.cli.inspect', 'summarise and plot an MCAP recording'),
    'study': ('rths_nodes.cli.study',
              'a parametric study: one engine run per point, on Dask, one Parquet table'),
}


class OneLineParser(argparse.ArgumentParser):
    """argparse whose refusals are one line naming the option (no usage block), exit 2."""

    def error(self, message):
        self.exit(2, f'{self.prog}: {message} (see --help)\n')


class DefaultsFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless it states it already or has none."""

    def _get_help_string(self, action):
        text = action.help or ''
        if 'default' in text or action.default in (None, False, argparse.SUPPRESS) \
                or not action.option_strings:
            return text
        return f'{text} (default: %(default)s)'


def warning_line(message, category, filename, lineno, file=None, line=None) -> str:
    """warnings.formatwarning for the command line: one line, no source location."""
    return f'rths: warning: {message}\n'


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog='rths', description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name, (_, help_text) in SUBCOMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if not argv or argv[0] in ('-h', '--help'):
        parser.print_help()
        return 0 if argv else 2
    if argv[0] not in SUBCOMMANDS:
        parser.print_usage(sys.stderr)
        print(f'rths: unknown command {argv[0]!r} (choose from {", ".join(SUBCOMMANDS)})',
              file=sys.stderr)
        return 2
    warnings.formatwarning = warning_line     # one line per warning, for every command
    module_name, help_text = SUBCOMMANDS[argv[0]]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            print(f'rths: the {argv[0]!r} command is not available in this build', file=sys.stderr)
            return 2
        raise
    command = OneLineParser(prog=f'rths {argv[0]}', description=help_text,
                            formatter_class=DefaultsFormatter)
    module.add_arguments(command)
    args = command.parse_args(argv[1:])
    return int(module.run(args) or 0)


if __name__ == '__main__':
    sys.exit(main())
