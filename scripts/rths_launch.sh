#!/usr/bin/env bash
# Start a virtual-RTHS run as six processes (one per node), wait for it, print the summary.
#
#   scripts/rths_launch.sh [--duration S] [--config YAML]... [--out RUN.mcap] [--seed N]
#                          [--mode lockstep|realtime]
#                          [--composed [--dds] | --host-target | --side target|host]
#                          [--rt-priority P]
#
# --composed runs the same six nodes in one process (one executor) instead of six, passing
# the loop topics from node to node within the process; add --dds to carry them through
# Fast DDS as between processes.  --host-target runs two, as a lab splits the rig: the
# target (clock, body, rate transition, actuator, recorder) composed, and the host (mooring)
# on its own, the two meeting through DDS.  --side runs one of those two, for a split over
# two machines: start `--side host` on the host, then `--side target` (which records and
# prints the summary) on the target, with the same configuration, seed and ROS_DOMAIN_ID,
# and ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (or ROS_STATIC_PEERS) set on both.  The
# recording is byte for byte the same in every layout.
#
# --rt-priority P starts every node under the real-time policy SCHED_FIFO at priority P
# (1-99; needs root or CAP_SYS_NICE), as a rig's control loop runs: a node woken by its
# input then runs at once instead of queueing behind ordinary work.
#
# The configuration is validated before any node starts.  Ctrl-C (or SIGTERM) stops every
# node cleanly and keeps the recording; if this script itself is killed, each node notices
# (PR_SET_PDEATHSIG) and shuts down on its own, so no process is left behind.
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${RTHS_VENV:-$root/.venv}
py="$venv/bin/python"
target_nodes=clock,wec_body,rate_transition,actuator,recorder
layout=six
dds=0
priority=()

out="runs/rths_$(date +%Y%m%d_%H%M%S).mcap"
pass=()
need_value() { [ "$2" -ge 2 ] || { echo "rths_launch: $1 needs a value (see --help)" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    --out) need_value "$1" $#; out="$2"; shift 2 ;;
    --duration|--config|--seed|--mode) need_value "$1" $#; pass+=("$1" "$2"); shift 2 ;;
    --composed) layout=composed; shift ;;
    --dds) dds=1; shift ;;
    --rt-priority)
      need_value "$1" $#
      if ! [[ "$2" =~ ^[0-9]+$ ]] || [ "$2" -lt 1 ] || [ "$2" -gt 99 ]; then
        echo "rths_launch: --rt-priority takes a priority from 1 to 99, not '$2'" >&2; exit 2
      fi
      priority=(chrt --fifo "$2"); shift 2 ;;
    --host-target) layout=host-target; shift ;;
    --side)
      need_value "$1" $#
      case "$2" in
        target|host) layout=$2; shift 2 ;;
        *) echo "rths_launch: --side takes target or host, not '$2'" >&2; exit 2 ;;
      esac ;;
    -h|--help) awk 'NR > 1 && !/^#/ {exit} NR > 1' "$0"; exit 0 ;;   # the comment above
    *) echo "rths_launch: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if [ $dds = 1 ] && [ $layout != composed ]; then
  echo "rths_launch: --dds applies to --composed only" >&2; exit 2
fi
if [ ${#priority[@]} -gt 0 ] && ! "${priority[@]}" true 2>/dev/null; then
  echo "rths_launch: cannot run under SCHED_FIFO here (${priority[*]}: needs root or" \
       "CAP_SYS_NICE); start without --rt-priority" >&2; exit 2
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

export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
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
start_node() {   # start_node NAME EXECUTABLE [ARGS...]: one process, logged to NAME.log
  local name=$1; shift
  "${priority[@]}" "$@" >"$rundir/$name.log" 2>&1 &
  pids[$name]=$!
}
lib="$venv/lib/rths_nodes"
case $layout in
  six)
    for n in recorder mooring actuator rate_transition wec_body clock; do
      start_node $n "$lib/$n" --ros-args -r "__node:=$n" --params-file "$params"
    done ;;
  composed)
    dds_arg=(); [ $dds = 1 ] && dds_arg=(--dds)
    start_node clock "$lib/composed" "${dds_arg[@]}" --ros-args --params-file "$params" ;;
  host-target|host|target)
    if [ $layout != target ]; then
      start_node mooring "$lib/mooring" --ros-args -r "__node:=mooring" --params-file "$params"
    fi
    if [ $layout != host ]; then
      start_node clock "$lib/composed" --nodes "$target_nodes" --ros-args \
        --params-file "$params"
    fi
    [ $layout = host ] && echo "rths_launch: host side up; waiting for the target" >&2 ;;
esac
# the process that knows when the run is over: the clock's (the host side: the mooring's)
main=clock
[ $layout = host ] && main=mooring
if [ $layout != host ]; then   # echo the clock's progress lines while it runs
  tail --pid="${pids[clock]}" -n +1 -F "$rundir/clock.log" 2>/dev/null |
    sed -u -n 's/.*\]: progress: /rths_launch: /p' >&2 &
fi

# Wait for the end of the run (or for an interrupt).
while kill -0 "${pids[$main]}" 2>/dev/null && [ $interrupted = 0 ]; do sleep 0.1; done
wait "${pids[$main]}" 2>/dev/null; clock_status=$?
if [ $interrupted = 0 ]; then
  wait_all 10 || { echo "rths_launch: nodes still running after the end; stopping them" >&2
                   stop_all INT; wait_all 5 || stop_all KILL; }
fi
for n in "${!pids[@]}"; do
  if grep -q -E "Traceback|configuration error" "$rundir/$n.log"; then
    echo "rths_launch: $n reported an error (last lines of $rundir/$n.log):" >&2
    tail -5 "$rundir/$n.log" >&2
  fi
done
if [ $layout = host ]; then
  echo "rths_launch: host side done; the target records the run and prints its summary" >&2
  [ $interrupted = 1 ] && exit 130
  exit $clock_status
fi
"$py" -m rths_nodes.summary_cli "$out"
summary_status=$?
[ $interrupted = 1 ] && exit 130
[ $summary_status -ne 0 ] && exit $summary_status
exit $clock_status
