#!/usr/bin/env bash
# Set up (idempotent) and run the whole test suite.  Extra arguments go to pytest.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup_env.sh"
cd "$root"
export RTHS_SKIP_SETUP=1
exec "$root/.venv/bin/python" -m pytest -q -p no:cacheprovider "$@" test
