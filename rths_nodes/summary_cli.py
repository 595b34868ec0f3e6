"""Print the summary of a recorded run: `python -m rths_nodes.summary_cli RUN.mcap`."""
import argparse
import sys

from .recording.reader import RecordingError
from .summary import summarize


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('mcap')
    args = parser.parse_args(argv)
    try:
        print(summarize(args.mcap).text())
    except (RecordingError, ValueError) as exc:
        print(f'rths: cannot summarise {args.mcap}: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
