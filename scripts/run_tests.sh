#!/usr/bin/env bash
# Set up (idempotent) and run the tests.
#   scripts/run_tests.sh                     the whole suite (test/)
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
exec "$root/.venv/bin/python" -m pytest -q -p no:cacheprovider "$@" "${where[@]}"
