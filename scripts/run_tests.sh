#!/usr/bin/env bash
# Set up (idempotent) and run the tests.
#   scripts/run_tests.sh                     the whole suite (test/), a worker per core
#   scripts/run_tests.sh test/test_x.py      only that file (any pytest path or node id)
#   scripts/run_tests.sh -k barrier          pytest options, over the whole suite
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
[ "${RTHS_SKIP_SETUP:-0}" = 1 ] || bash "$root/scripts/setup_env.sh"
cd "$root"
export RTHS_SKIP_SETUP=1
where=(test)
for arg in "$@"; do   # a test path or node id given: run only that
  case "$arg" in -*) ;; *) [ -e "${arg%%::*}" ] && where=() ;; esac
done
# The whole suite runs its files in parallel, one file per worker at a time (pytest-xdist
# --dist loadfile: a file's module fixtures are made once, and the README's examples run in
# their order), one worker per core up to RTHS_TEST_WORKERS (default 4).  Each worker's
# graph runs get their own ROS_DOMAIN_IDs (test/graph_tools.domain_id).  A path or node id
# given, or RTHS_TEST_WORKERS=0: one process, as plain pytest runs it.  The whole suite ends
# with its 15 slowest tests (their wall time), so that what makes it long is seen.
parallel=()
if [ ${#where[@]} -gt 0 ]; then
  workers=$(nproc)
  max=${RTHS_TEST_WORKERS:-4}
  [ "$workers" -le "$max" ] || workers=$max
  parallel=(--durations=15)
  [ "$workers" -lt 2 ] || parallel+=(-n "$workers" --dist loadfile)
fi
exec "$root/.venv/bin/python" -m pytest -q -p no:cacheprovider "${parallel[@]}" "$@" "${where[@]}"
