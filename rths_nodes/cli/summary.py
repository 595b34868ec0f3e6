"""Print the summary of a recorded run: `python -m rths_nodes.cli.summary RUN.mcap`.

Exit status: 0; 1 when the recording cannot be summarised, or is cut short (its readable
prefix is summarised, with the warning every reader gives).
"""
import argparse
import sys

from ..recording.reader import RecordingError, reports_cut_files
from ..summary import summarize


@reports_cut_files
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('mcap', metavar='RUN.mcap', help='the recording (never modified)')
    args = parser.parse_args(argv)
    try:
        print(summarize(args.mcap).text())
    except (RecordingError, ValueError) as exc:
        print(f'rths: cannot summarise the run: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
