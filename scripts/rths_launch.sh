#!/usr/bin/env bash
# Start a virtual-RTHS run as six processes (one per node), wait for it, print the summary.
#
#   scripts/rths_launch.sh [--duration S] [--config YAML]... [--out RUN.mcap] [--seed N]
#                          [--mode lockstep|realtime] [--composed [--dds] | --host-target]
#
# --composed runs the same six nodes in one process (one executor) instead of six, passing
# the loop topics from node to node within the process; add --dds to carry them through
# Fast DDS as between processes.  --host-target runs two, as a lab splits the rig: the
# target (clock, body, rate transition, actuator, recorder) composed, and the host (mooring)
# on its own, the two meeting through DDS.  The recording is byte for byte the same in all.
#
# The configuration is validated before any node starts.  Ctrl-C (or SIGTERM) stops every
# node cleanly and keeps the recording; if this script itself is killed, each node notices
# (PR_SET_PDEATHSIG) and shuts down on its own, so no process is left behind.
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${RTHS_VENV:-$root/.venv}
py="$venv/bin/python"
nodes=(recorder mooring actuator rate_transition wec_body clock)
composed=0
composed_args=()

out="runs/rths_$(date +%Y%m%d_%H%M%S).mcap"
pass=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --duration|--config|--seed|--mode) pass+=("$1" "$2"); shift 2 ;;
    --composed) nodes=(clock); composed=1; shift ;;
    --dds) composed_args=(--dds); shift ;;
    --host-target) nodes=(clock mooring); composed=2; shift ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "rths_launch: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if [ ${#composed_args[@]} -gt 0 ] && [ $composed != 1 ]; then
  echo "rths_launch: --dds applies to --composed only" >&2; exit 2
fi
# Set up (or check, about a second) everything the run needs; tests skip this.
if [ "${RTHS_SKIP_SETUP:-0}" != 1 ]; then
  bash "$root/scripts/setup_env.sh" || exit 1
fi
mkdir -p "$(dirname "$out")"
rundir="${out%.mcap}_logs"
mkdir -p "$rundir"
params="$rundir/parameters.yaml"
"$py" -m rths_nodes.launch_prep "${pass[@]}" --out "$out" --write "$params" || exit 2

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}
export AMENT_PREFIX_PATH=${AMENT_PREFIX_PATH:-$venv}
export PYTHONUNBUFFERED=1

declare -A pids=()
stop_all() {
  local sig=$1
  for n in "${!pids[@]}"; do kill "-$sig" "${pids[$n]}" 2>/dev/null; done
}
wait_all() {   # wait up to $1 seconds for every node to exit
  local deadline=$(( $(date +%s) + $1 ))
  for n in "${!pids[@]}"; do
    while kill -0 "${pids[$n]}" 2>/dev/null; do
      [ "$(date +%s)" -ge "$deadline" ] && return 1
      sleep 0.05
    done
  done
  return 0
}
interrupted=0
on_signal() {
  interrupted=1
  echo "rths_launch: stopping every node (recording is kept)" >&2
  stop_all INT
  wait_all 10 || stop_all KILL
}
trap on_signal INT TERM

echo "rths_launch: ROS_DOMAIN_ID=$ROS_DOMAIN_ID, logs in $rundir" >&2
if [ $composed = 1 ]; then
  "$venv/lib/rths_nodes/composed" "${composed_args[@]}" --ros-args --params-file "$params" >"$rundir/clock.log" 2>&1 &
  pids[clock]=$!
elif [ $composed = 2 ]; then
  "$venv/lib/rths_nodes/mooring" --ros-args -r "__node:=mooring" --params-file "$params" \
    >"$rundir/mooring.log" 2>&1 &
  pids[mooring]=$!
  "$venv/lib/rths_nodes/composed" --nodes clock,wec_body,rate_transition,actuator,recorder \
    --ros-args --params-file "$params" >"$rundir/clock.log" 2>&1 &
  pids[clock]=$!
else
  for n in "${nodes[@]}"; do
    "$venv/lib/rths_nodes/$n" --ros-args -r "__node:=$n" --params-file "$params" \
      >"$rundir/$n.log" 2>&1 &
    pids[$n]=$!
  done
fi

# The clock decides when the run is over; wait for it (or for an interrupt).
while kill -0 "${pids[clock]}" 2>/dev/null && [ $interrupted = 0 ]; do sleep 0.1; done
wait "${pids[clock]}" 2>/dev/null; clock_status=$?
if [ $interrupted = 0 ]; then
  wait_all 10 || { echo "rths_launch: nodes still running after the end; stopping them" >&2
                   stop_all INT; wait_all 5 || stop_all KILL; }
fi
for n in "${nodes[@]}"; do
  if grep -q -E "Traceback|configuration error" "$rundir/$n.log"; then
    echo "rths_launch: $n reported an error (last lines of $rundir/$n.log):" >&2
    tail -5 "$rundir/$n.log" >&2
  fi
done
"$py" -m rths_nodes.summary_cli "$out"
summary_status=$?
[ $interrupted = 1 ] && exit 130
[ $summary_status -ne 0 ] && exit $summary_status
exit $clock_status
